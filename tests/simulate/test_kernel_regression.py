"""The trajectory kernel reproduces the recorded fixture (see ``kernel_fixture``):
trajectories, spike times and counts, summaries, envelope margins, jump records and a
Zeno stop of both examples; bit for bit on the platform that recorded it, to the
integrator's accuracy (integers exactly) on one whose elementary functions round
differently."""

from __future__ import annotations

import numpy as np
import pytest
from kernel_fixture import FINGERPRINT_KEY, FIXTURE, compute, fingerprint


@pytest.fixture(scope="module")
def current():
    return compute()


@pytest.fixture(scope="module")
def reference():
    with np.load(FIXTURE) as z:
        return {k: z[k] for k in z.files}


#: Off the recording platform: floats agree to this relative accuracy of each array's
#: scale (the integrator's rtol is 1e-9; a moved step changes the state by about that).
CROSS_PLATFORM_RTOL = 1e-7


@pytest.fixture(scope="module")
def same_platform(reference):
    return np.array_equal(reference[FINGERPRINT_KEY], fingerprint())


def test_same_runs(current, reference):
    assert sorted(current) == sorted(k for k in reference if k != FINGERPRINT_KEY)


def _agrees(a: np.ndarray, b: np.ndarray, exact: bool, key: str) -> bool:
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    if key.endswith("sha256") and not exact:  # a digest of floats: only comparable bit for bit
        return True
    if exact or a.dtype.kind in "iub":
        return np.array_equal(a, b, equal_nan=True)
    finite = np.isfinite(b)
    if not np.array_equal(finite, np.isfinite(a)) or not np.array_equal(a[~finite], b[~finite], equal_nan=True):
        return False
    scale = float(np.max(np.abs(b[finite]))) if finite.any() else 0.0
    return bool(np.all(np.abs(a[finite] - b[finite]) <= CROSS_PLATFORM_RTOL * scale))


@pytest.mark.parametrize("prefix", ["single_link_manipulator/", "cart_pendulum/", "open_generic/"])
def test_kernel_reproduces_the_fixture(current, reference, same_platform, prefix):
    keys = [k for k in reference if k.startswith(prefix)]
    assert len(keys) > 5
    differ = [k for k in keys if not _agrees(current[k], reference[k], same_platform, k)]
    how = "bit for bit" if same_platform else f"to {CROSS_PLATFORM_RTOL:g} of each array's scale"
    assert not differ, f"differ from the reference kernel ({how}): {differ}"


def test_cross_platform_comparison_still_catches_a_changed_kernel(reference):
    """The tolerant comparison is not blind: a change of one part in a million, a
    changed spike count or a moved non-finite entry fails it."""
    x = reference["cart_pendulum/d0.01/ic0/x_p"]
    assert _agrees(x * (1 + 1e-9), x, False, "x_p") and not _agrees(x * (1 + 1e-6), x, False, "x_p")
    counts = reference["cart_pendulum/d0.01/ic0/counts"]
    assert not _agrees(counts + 1, counts, False, "counts")
    isi = reference["cart_pendulum/d0.01/batch/isi"].copy()
    moved = isi.copy()
    moved.flat[np.argmax(np.isfinite(moved.ravel()))] = np.inf
    assert not _agrees(moved, isi, False, "isi")
