"""A new encoder kind is one class and its registration (issue 25): this file is all that
the half-reset encoder below needs (0 library files), and it certifies and simulates through
the public API like integrate-and-fire.

The half-reset encoder fires when a neuron's potential reaches its threshold Delta, as
integrate-and-fire does, but its compiled fire resets the potential by Delta/2 (not Delta)
and jumps the decoder by alpha/2 (not alpha).  After its first spike a neuron's potential
stays in [Delta/2, Delta] and it fires every Delta/2 of integrated input: from an initial
potential of Delta/2 it is integrate-and-fire at Delta/2, with amplitudes alpha/2 and
initial potential 0.  That is the prediction the test checks: the same spike times as
integrate-and-fire at half the threshold, about twice the spikes of integrate-and-fire at
the same threshold, and the certificate (its E-box, its dwell time) of the former.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from spikecert._jit import njit
from spikecert.certify import certify
from spikecert.model import ENCODERS, IntegrateAndFire
from spikecert.simulate import simulate_one
from spikecert.simulate._kernels import J_FAIL, J_NEED_F, J_NEV, STATUS_DONE, STATUS_ZENO, EncoderPair, _scan_channel
from spikecert.simulate.simulator import KERNEL_ENCODERS
from spikecert.spec import load_spec

SMALL = Path(__file__).resolve().parents[1] / "sweep" / "data" / "small_loop.toml"
HALF_CODE = 7


@njit(cache=False, nogil=True, error_model="numpy", _nrt=False)
def _fire_half(t, t_best, merge_tol, cf, enc, sv, wk, out):  # pragma: no cover - compiled
    """Integrate-and-fire's fire (spikecert.simulate._kernels._fire) with the reset by
    Delta/2 and the jump by alpha/2 (the two lines marked)."""
    n_y = enc.C_y.shape[0]
    status = STATUS_DONE
    for c in range(n_y):
        wk.gamma[c] = 0.0
        if wk.t_cross[c] > t_best + merge_tol:
            continue
        for lo in range(2):
            if wk.l_cross[c] != lo and wk.l_cross[c] != 2:
                continue
            sv.xi[c, lo] = max(sv.xi[c, lo] - 0.5 * enc.thr[c, lo], 0.0)  # the reset: Delta / 2
            k = sv.counts[c, lo]
            if cf.store_spikes:
                out.spikes[c, lo, k] = t
            if k > 0 and t - sv.isi[c, lo, 0] < sv.isi[c, lo, 1]:
                sv.isi[c, lo, 1] = t - sv.isi[c, lo, 0]
            sv.isi[c, lo, 0] = t
            sv.counts[c, lo] = k + 1
            wk.gamma[c] += 0.5 * (enc.amp[c, 0] if lo == 0 else -enc.amp[c, 1])  # the jump: alpha / 2
            if k + 1 > cf.max_rate * t + cf.zeno_burst:
                status = STATUS_ZENO
                sv.ist[J_FAIL] = 2 * c + lo
    n = sv.s.shape[0]
    e = sv.ist[J_NEV]
    if cf.events:
        for i in range(n):
            out.ev_x[e, 0, i] = sv.s[i]
    for i in range(n):
        acc = 0.0
        for c in range(n_y):
            acc += enc.J[i, c] * wk.gamma[c]
        sv.s[i] += acc
    sv.ist[J_NEED_F] = 1
    if cf.events:
        for i in range(n):
            out.ev_x[e, 1, i] = sv.s[i]
        out.ev_t[e] = t
        for c in range(n_y):
            out.ev_I[e, c] = sv.I[c]
            out.ev_xi[e, c, 0] = sv.xi[c, 0]
            out.ev_xi[e, c, 1] = sv.xi[c, 1]
        sv.ist[J_NEV] = e + 1
    return status


class HalfReset(IntegrateAndFire):
    """Integrate-and-fire whose spikes reset the potential by Delta/2 and carry alpha/2."""

    kind: ClassVar[str] = "iaf-half"
    kernel_code: ClassVar[int] = HALF_CODE

    def error_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Each potential stays in [min(xi(0), Delta/2), Delta], and a spike takes Delta/2
        of its integral: xi_l(t) - xi_l(0) is in [min(0, Delta_l/2 - xi_l(0)), Delta_l - xi_l(0)]."""
        xi0, th = self.initial_potential, self.thresholds
        low = np.minimum(0.0, 0.5 * th - xi0)
        high = th - xi0
        return low[:, 0] - high[:, 1], high[:, 0] - low[:, 1]

    def dwell_time(self, pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
        """A neuron integrates Delta/2 between two spikes."""
        return 0.5 * super().dwell_time(pos, neg)


@pytest.fixture
def registered(monkeypatch):
    """The half-reset kind in both registries (ENCODERS for spec files, KERNEL_ENCODERS for
    the simulator): its whole registration."""
    monkeypatch.setitem(ENCODERS, HalfReset.kind, HalfReset)
    monkeypatch.setitem(KERNEL_ENCODERS, HALF_CODE, EncoderPair.of(_scan_channel, _fire_half))


def _spec(tmp_path: Path, name: str, threshold: float, encoder: str) -> Path:
    text = SMALL.read_text(encoding="utf-8")
    text = text.replace("[encoder]\namplitude_ratio = 1\ninitial_potential = 0\n", f"[encoder]\n{encoder}\n", 1)
    text = text.replace("thresholds = [0.01]", f"thresholds = [{threshold!r}]", 1)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.slow  # compiles the kernel once more, specialized on the half-reset pair (tens of seconds)
def test_a_kind_registered_in_a_test_certifies_and_simulates_as_predicted(tmp_path, registered):
    delta = 0.01
    half = load_spec(_spec(tmp_path, "half", delta, 'kind = "iaf-half"\ninitial_potential = 0.5'))
    same = load_spec(_spec(tmp_path, "same", delta, "initial_potential = 0.5"))  # integrate-and-fire at Delta
    twin = load_spec(_spec(tmp_path, "twin", delta / 2, "initial_potential = 0"))  # and at Delta / 2
    assert type(half.loops[0].encoder) is HalfReset

    c_half, c_same, c_twin = certify(half), certify(same), certify(twin)
    assert c_half.verdict == c_same.verdict == c_twin.verdict == "certified"
    (b_half,), (b_same,), (b_twin,) = ([b for b in c.bounds if not b.continuous] for c in (c_half, c_same, c_twin))
    # Its certificate is integrate-and-fire's at Delta / 2 (its box and dwell time), tighter than at Delta.
    np.testing.assert_allclose(b_half.ultimate_bound_xp, b_twin.ultimate_bound_xp, rtol=1e-12)
    np.testing.assert_allclose(b_half.min_interspike_time, b_twin.min_interspike_time, rtol=1e-12)
    assert b_half.ultimate_bound_xp < b_same.ultimate_bound_xp

    x0, kw = [0.3, 0.0], dict(horizon=2.0, window=(1.5, 2.0))
    run_half = simulate_one(half.loops[0], x0, **kw)
    run_same = simulate_one(same.loops[0], x0, **kw)
    run_twin = simulate_one(twin.loops[0], x0, **kw)
    # The predicted spike pattern: integrate-and-fire's at Delta / 2, spike for spike ...
    np.testing.assert_array_equal(run_half.spike_counts, run_twin.spike_counts)
    assert run_half.n_spikes > 0
    for mine, theirs in zip(run_half.spike_times, run_twin.spike_times):
        for l in range(2):
            np.testing.assert_allclose(mine[l], theirs[l], rtol=0, atol=1e-9)
    np.testing.assert_allclose(run_half.x_p, run_twin.x_p, rtol=1e-9, atol=1e-12)
    # ... and about twice the spikes of integrate-and-fire at the same Delta.
    assert 1.8 * run_same.n_spikes < run_half.n_spikes < 2.2 * run_same.n_spikes
