"""The trajectory kernel reproduces, bit for bit, the fixture written by the kernel
before its split into helpers (see ``kernel_fixture``): trajectories, spike times and
counts, summaries, envelope margins, jump records and a Zeno stop of both examples."""

from __future__ import annotations

import numpy as np
import pytest
from kernel_fixture import FIXTURE, compute


@pytest.fixture(scope="module")
def current():
    return compute()


@pytest.fixture(scope="module")
def reference():
    with np.load(FIXTURE) as z:
        return {k: z[k] for k in z.files}


def test_same_runs(current, reference):
    assert sorted(current) == sorted(reference)


@pytest.mark.parametrize("prefix", ["single_link_manipulator/", "cart_pendulum/", "open_generic/"])
def test_bit_for_bit(current, reference, prefix):
    keys = [k for k in reference if k.startswith(prefix)]
    assert len(keys) > 5
    differ = [k for k in keys if not (current[k].dtype == reference[k].dtype
                                      and np.array_equal(current[k], reference[k], equal_nan=True))]
    assert not differ, f"differ from the reference kernel: {differ}"
