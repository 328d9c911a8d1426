"""Fixtures of the CI-gate tests: small spec files, mixed spec folders, the pytester plugin.

The heavy modules are imported here, before any in-process pytester run: pytester
restores ``sys.modules`` after each inner run, and modules first imported inside one
(numpy extensions, cvxpy, numba) must not be dropped and imported again.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cvxpy  # noqa: F401  (see the module docstring; spikecert.certify imports it only to solve an LMI)
import pytest
from ci_support import BROKEN_TEXT, FAILING, write_spec

import spikecert.certify  # noqa: F401  (see the module docstring)
import spikecert.ci.baseline  # noqa: F401
import spikecert.ci.junit  # noqa: F401
import spikecert.ci.pytest_plugin  # noqa: F401
import spikecert.ci.runner  # noqa: F401
import spikecert.ci.validation  # noqa: F401
import spikecert.cli  # noqa: F401
import spikecert.simulate  # noqa: F401


def pytest_configure(config: pytest.Config) -> None:
    # ``pytest_plugins = ["pytester"]`` is refused in a conftest below the rootdir when
    # the whole suite runs (it loads late); registering the plugin here works in both cases.
    if not config.pluginmanager.has_plugin("pytester"):
        config.pluginmanager.import_plugin("pytester")


@pytest.fixture
def passing_spec(tmp_path) -> Path:
    return write_spec(tmp_path / "specs" / "first_order.toml")


@pytest.fixture
def failing_spec(tmp_path) -> Path:
    target = tmp_path / "specs" / "unstable_poles.toml"
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(FAILING, target)
    return target


@pytest.fixture
def broken_spec(tmp_path) -> Path:
    target = tmp_path / "specs" / "broken.toml"
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(BROKEN_TEXT, encoding="utf-8")
    return target


@pytest.fixture
def in_tmp(tmp_path, monkeypatch) -> Path:
    """Run in ``tmp_path`` (baseline files are keyed by paths relative to the cwd)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path
