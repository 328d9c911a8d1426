"""Shared fixtures of the falsify tests: the cart-pendulum at one threshold, certified, and
the bounded-signal LTI loop of tests/falsify/data/bounded_noise.toml."""

from __future__ import annotations

from pathlib import Path

import pytest
from memo import certified

from spikecert.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
CART = ROOT / "examples" / "cart_pendulum.toml"
BOUNDED = Path(__file__).resolve().parent / "data" / "bounded_noise.toml"


@pytest.fixture(scope="session")
def cart():
    study = load_spec(CART).with_thresholds([0.01])
    return study, certified(study)


@pytest.fixture(scope="session")
def bounded():
    study = load_spec(BOUNDED).with_thresholds([0.01])
    return study, certified(study)
