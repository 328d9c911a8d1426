"""The leaky integrate-and-fire encoder's certificate (THEORY 9.2) on THEORY 9's loop T:
the link's part of each row is H + a K against the potentials' box [-Delta_2, Delta_1]
(not the E-box), plus sup|K| |Xi(0)| from t = 0; 9.2's table; the check leak_silence;
and the bounds against the independent judge of theory/sec9 from the worst states the
spec allows (xi(0) near Delta)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from spikecert.certify import certify
from spikecert.certify.bounds import error_response, spike_error_bounds
from spikecert.certify.kernels import l1_parts
from spikecert.certify.routes import LEAK_REFINEMENT_REFUSED
from spikecert.model.encoders import IntegrateAndFire, LeakyIntegrateAndFire
from spikecert.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
LOOP_T = Path(__file__).resolve().parent / "specs" / "leaky_loop_t.toml"
DELTA = 0.05
# Loop T's closed loop in X = (x, x_f): X' = A X - B_e e, the row x.
A_T = np.array([[1.0, -4.0], [20.0, -20.0]])
B_T = np.array([[0.0], [20.0]])
R_T = np.array([[1.0, 0.0]])


def _spec(tmp_path: Path, leak: float, *, xi0: str = "[[0.9, 0]]", plant: str | None = None,
          gain: str | None = None) -> Path:
    text = LOOP_T.read_text(encoding="utf-8").replace("leak = 2.0", f"leak = {leak!r}", 1)
    text = text.replace("initial_potential = [[0.9, 0]]", f"initial_potential = {xi0}", 1)
    if plant is not None:
        text = text.replace("A = [[1]]", f"A = [[{plant}]]", 1)
    if gain is not None:
        text = text.replace("D = [[-4]]", f"D = [[{gain}]]", 1)
    path = tmp_path / f"leak_{leak}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _entry(cert):
    (entry,) = [b for b in cert.bounds if not b.continuous]
    return entry


def _check(cert, check_id="leak_silence"):
    (res,) = [c for c in cert.checks if c.id == check_id]
    return res


@pytest.mark.parametrize("leak, limsup, all_time", [(2.0, 0.401, 1.088), (10.0, 0.799, 1.486), (40.0, 2.799, 3.486)])
def test_the_bounds_of_theory_9_2s_table(tmp_path, leak, limsup, all_time):
    """9.2's table: the limsup bound is Delta |H + a K|_1 + the disturbance's steady amplitude
    (0.401 / 0.799 / 2.799); the all-time bound on |x| from |x(0)| <= 0.5, xi(0) = (0.9 Delta,
    0) is above the judge's 1.088 / 1.486 / 3.486 by the rigorous peak and disturbance terms
    (0.028 at every a: the ideal encoder's share, not the leak's)."""
    cert = certify(load_spec(_spec(tmp_path, leak)))
    entry = _entry(cert)
    assert cert.certified
    assert entry.ultimate_bound_xp == pytest.approx(limsup, abs=5e-4)
    reach = float(entry.tight.ebox.y_reach_all[0])
    assert all_time < reach < all_time + 0.03
    # the leak's dwell time from t = 0 at that all-time bound, larger than Delta / Y
    # (the Y it is read at is the smaller of that and the envelope family's: at most ``reach``)
    dwell = np.asarray(entry.dwell_time_from_t0)
    used = leak * DELTA / -np.expm1(-leak * dwell)  # the Y of (1/a) ln(Y / (Y - a Delta)) = dwell
    assert np.all(used <= reach * (1 + 1e-12)) and np.all(used > 0.5 * reach)
    assert np.all(dwell >= math.log(reach / (reach - leak * DELTA)) / leak * (1 - 1e-12))
    assert np.all(dwell > DELTA / used)
    assert entry.details.ebox.limsup_refinement.reason == LEAK_REFINEMENT_REFUSED


def test_without_a_leak_the_certificate_is_the_ideal_one(tmp_path):
    """leak = 0: the leaky kind's functional is the E-box, every bound identical."""
    leaky, ideal = _entry(certify(load_spec(_spec(tmp_path, 0.0)))), None
    text = LOOP_T.read_text(encoding="utf-8").replace("leak = 2.0\n", "", 1)
    (tmp_path / "ideal.toml").write_text(text, encoding="utf-8")
    ideal = _entry(certify(load_spec(tmp_path / "ideal.toml")))
    assert leaky.ultimate_bound_xp == ideal.ultimate_bound_xp
    assert leaky.envelope == ideal.envelope
    assert leaky.dwell_time_from_t0 == ideal.dwell_time_from_t0
    assert leaky.tight.ebox.y_reach_all.tolist() == ideal.tight.ebox.y_reach_all.tolist()


def test_the_leaky_bound_is_not_the_e_box_one(tmp_path):
    """The E-box of error_box() (shifted by Xi(0)) against H + a K would be unsound
    (THEORY 9.2): the certificate's limsup bound is the potentials' box, the same at any
    xi(0); the E-box with xi(0) = (0.9 Delta, 0) would give a different number."""
    at = {xi: _entry(certify(load_spec(_spec(tmp_path, 2.0, xi0=xi)))) for xi in ("[[0.9, 0]]", "[[0, 0]]")}
    assert at["[[0.9, 0]]"].ultimate_bound_xp == at["[[0, 0]]"].ultimate_bound_xp
    # ... and the all-time bound grows by sup|K| |Xi(0)| = 3.298 * 0.045 (sup|K| = |H|_1 / 2 on T)
    grow = float(at["[[0.9, 0]]"].tight.ebox.y_reach_all[0] - at["[[0, 0]]"].tight.ebox.y_reach_all[0])
    assert grow == pytest.approx(3.29807 * 0.9 * DELTA, rel=1e-4)
    enc = LeakyIntegrateAndFire(thresholds=[[DELTA, DELTA]], initial_potential=[[0.9 * DELTA, 0.0]], leak=2.0)
    fn = enc.error_functional()
    np.testing.assert_array_equal([fn.lo[0], fn.hi[0]], [-DELTA, DELTA])
    assert [fn.lo[0], fn.hi[0]] != list(np.ravel(enc.error_box()))


def test_error_response_against_a_fine_grid(tmp_path):
    """The Theorem's functional on loop T against a direct quadrature of H + a K (both
    neurons' leaks, a_1 != a_2: max(up, down)), and sup|K| from above."""
    h = 1e-5
    t = np.arange(0.0, 4.0, h)
    E = np.array([expm(A_T * s) for s in (h,)])[0]
    K = np.empty_like(t)
    X = B_T[:, 0].copy()
    for k in range(t.size):  # K(t) = R exp(A t) B
        K[k] = R_T[0] @ X
        X = E @ X
    H = np.gradient(K, h)
    enc = LeakyIntegrateAndFire(thresholds=[[DELTA, 2 * DELTA]], initial_potential=[[0.0, 0.5 * DELTA]],
                                leak=[[2.0, 10.0]])
    fn = enc.error_functional()
    pos0, neg0 = l1_parts(A_T, B_T, R_T @ A_T)
    lim, all_t = error_response(fn, pos0, neg0, A=A_T, B=B_T, R=R_T, tol=_tol())
    parts = [(h * np.clip(H + a * K, 0, None).sum(), h * np.clip(-(H + a * K), 0, None).sum()) for a in (2.0, 10.0)]
    (p1, n1), (p2, n2) = parts
    expect = max(DELTA * p1 + 2 * DELTA * n2, DELTA * n1 + 2 * DELTA * p2)
    assert float(lim[0]) == pytest.approx(expect, rel=2e-4)
    assert float(lim[0]) >= expect * (1 - 1e-4)
    assert float(all_t[0] - lim[0]) >= np.abs(K).max() * 0.5 * DELTA  # sup|K| |Xi(0)| from above
    assert float(all_t[0] - lim[0]) == pytest.approx(np.abs(K).max() * 0.5 * DELTA, rel=1e-3)


def _tol():
    from spikecert.tolerances import DEFAULT_TOLERANCES
    return DEFAULT_TOLERANCES


def test_the_decoder_bounds_limsup_and_all_time(tmp_path):
    """The LMI route's y_hat_e (THEORY 9.2): C_f A_f exp(A_f s) B_f + a C_f exp(A_f s) B_f
    with the atom C_f B_f against the potentials' box; sup ||C_f exp(A_f t) B_f|| |Xi(0)|
    only from t = 0.  The ideal encoder's two bounds are one (the certificate unchanged)."""
    study = load_spec(_spec(tmp_path, 2.0))
    low = study.spiking_cases[0].loop.lower()
    lim, all_t = spike_error_bounds(low, LeakyIntegrateAndFire(thresholds=[[DELTA, DELTA]],
                                                               initial_potential=[[0.9 * DELTA, 0.0]], leak=2.0))
    # decoder 20 / (s + 20): K = 20 e^{-20 t} (atom 20), H = -400 e^{-20 t}; H + 2 K = -360 e^{-20 t}
    # BR = Delta (20 + 18) against [-Delta, Delta]; sup |K| = 20 -> + 20 * 0.9 Delta
    assert float(lim[0]) == pytest.approx(DELTA * (20 + 18), rel=1e-6)
    assert float(all_t[0]) == pytest.approx(DELTA * (20 + 18) + 20 * 0.9 * DELTA, rel=1e-6)
    ideal = spike_error_bounds(low, IntegrateAndFire(thresholds=[[DELTA, DELTA]],
                                                     initial_potential=[[0.9 * DELTA, 0.0]]))
    assert ideal[0].tolist() == ideal[1].tolist()


def test_the_leak_dwell_time():
    enc = LeakyIntegrateAndFire(thresholds=[[0.1, 0.2]], leak=[[2.0, 0.0]])
    Y = np.array([0.5])
    got = enc.dwell_time(Y, Y)
    assert got[0, 0] == pytest.approx(math.log(0.5 / (0.5 - 0.2)) / 2.0, rel=1e-14)
    assert got[0, 1] == pytest.approx(0.2 / 0.5, rel=1e-14)  # a = 0: Delta / Y
    # Y <= a Delta: never fires again (inf), at the silence threshold itself too
    assert np.isinf(enc.dwell_time(np.array([0.2]), np.array([0.0]))).all()
    assert math.isfinite(enc.dwell_time(np.array([0.2 * (1 + 1e-12)]), np.array([1.0]))[0, 0])
    # input_bound inverts it (bound_quality and leak_silence read the Y behind a dwell time)
    Y2 = np.array([0.7])
    np.testing.assert_allclose(enc.input_bound(enc.dwell_time(Y2, Y2)), [[0.7, 0.7]], rtol=1e-12)
    np.testing.assert_allclose(enc.input_bound(np.array([[np.inf, np.inf]])), [[0.2, 0.0]])


def test_leak_silence_prints_the_thresholds_and_passes_on_loop_t(tmp_path):
    cert = certify(load_spec(_spec(tmp_path, 2.0)))
    res = _check(cert)
    entry = _entry(cert)
    assert res.status == "pass"
    # Y / (a Delta) - 1 with Y the steady input bound, here the ultimate bound on |x|
    assert res.margin == pytest.approx(entry.ultimate_bound_xp / (2.0 * DELTA) - 1, rel=1e-9)
    assert "s_1^+ 0.1; s_1^- 0.1" in res.detail
    np.testing.assert_allclose(res.data["cases"][0]["silence"], [[0.1, 0.1]])


def test_leak_silence_reads_each_case_at_its_own_thresholds(tmp_path):
    """Two threshold cases: a Delta and the Y behind each case's dwell time at that case's
    Delta (on loop T the steady input bound is the ultimate bound on |x|)."""
    path = _spec(tmp_path, 2.0)
    path.write_text(path.read_text(encoding="utf-8").replace("thresholds = [0.05]", "thresholds = [0.05, 0.1]"),
                    encoding="utf-8")
    cert = certify(load_spec(path))
    res = _check(cert)
    entries = [b for b in cert.bounds if not b.continuous]
    assert res.status == "pass" and len(res.data["cases"]) == 2
    for entry, case, delta in zip(entries, res.data["cases"], (0.05, 0.1)):
        np.testing.assert_allclose(case["silence"], [[2.0 * delta] * 2], rtol=1e-15)
        np.testing.assert_allclose(case["input_bound"], [[entry.ultimate_bound_xp] * 2], rtol=1e-9)
    assert "s_1^+ 0.2" in res.detail
    worst = min(b.ultimate_bound_xp / (2.0 * d) for b, d in zip(entries, (0.05, 0.1)))
    assert res.margin == pytest.approx(worst - 1, rel=1e-9)


def test_leak_silence_fails_where_the_channel_is_proven_silent(tmp_path):
    """Loop W (x' = -x - 0.5 x_f + d) at a = 10: the certified steady |x| (0.319) is below
    a Delta = 0.5, so neither neuron fires once the transient has decayed."""
    cert = certify(load_spec(_spec(tmp_path, 10.0, plant="-1", gain="-0.5")))
    res = _check(cert)
    assert res.status == "fail" and res.margin == -1.0 and not cert.certified
    assert "channel 1" in res.detail and "no spike" in res.detail
    entry = _entry(cert)
    assert entry.ultimate_bound_xp < 10.0 * DELTA
    assert np.isinf(np.asarray(entry.min_interspike_time)).all()
    zeno = _check(cert, "zeno_dwell_time")  # said in words, not "inf s (max rate 0/s)"
    assert "no neuron fires once the transient has decayed" in zeno.detail and "inf" not in zeno.detail


def test_leak_silence_skips_without_a_leak(tmp_path):
    res = _check(certify(load_spec(_spec(tmp_path, 0.0))))
    assert res.status == "skip" and "no leak" in res.detail


def test_the_seed_bounds_that_rest_on_the_e_box_are_left_out(tmp_path):
    entry = _entry(certify(load_spec(_spec(tmp_path, 2.0))))
    assert "x_fe_bound" not in entry.seed and "y_hat_e_bound" not in entry.seed
    assert "gamma_z" in entry.seed


@pytest.mark.parametrize("leak", [2.0, pytest.param(10.0, marks=pytest.mark.slow),
                                  pytest.param(40.0, marks=pytest.mark.slow)])  # the bounds of all three: above
def test_the_judge_beats_no_bound_from_the_worst_states(tmp_path, monkeypatch, leak):
    """Loop T simulated by the independent judge (theory/sec9/judge.py: exact flows, the
    leak in the potentials) from x(0) = +-0.5 and the potential xi(0) the spec allows
    nearest Delta (0.99 Delta on either neuron), four disturbance phases: |x| never above
    the all-time bound, late |x| never above the limsup bound, no spike closer than the
    dwell time from t = 0."""
    monkeypatch.syspath_prepend(str(ROOT / "theory" / "sec9"))
    monkeypatch.delitem(sys.modules, "judge", raising=False)
    from judge import Link, Sim

    A = np.array([[1.0, -4.0], [0.0, -20.0]])  # the judge's x_f jumps at spikes (J)
    worst_all = worst_late = 0.0
    least_isi = math.inf
    for xi0 in ([[0.99, 0]], [[0, 0.99]]):
        entry = _entry(certify(load_spec(_spec(tmp_path, leak, xi0=str(xi0)))))
        reach = float(entry.tight.ebox.y_reach_all[0])
        dwell = float(np.min(entry.dwell_time_from_t0))
        for x0 in (0.5, -0.5):
            for phase in (-math.pi / 2, 0.0, 1.5, 3.0):
                link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                            th=np.full((1, 2), DELTA), leak=leak, xi0=DELTA * np.array(xi0, dtype=float))
                out = Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, phase)], n_p=1, hsub=2e-3).run(
                    np.array([x0, 0.0]), 10.0, window=(6.0, 10.0))
                assert out["xmax_all"] <= reach
                worst_all = max(worst_all, out["xmax_all"])
                worst_late = max(worst_late, out["xmax_win"])
                least_isi = min(least_isi, float(np.min(out["isi"][0])))
                assert least_isi >= dwell
        assert worst_late <= entry.ultimate_bound_xp
    assert worst_all > 0.5 and worst_late > 0.25  # the runs reached their bounds' scale


REGION = ROOT / "tests" / "falsify" / "data" / "local_region.toml"


def test_the_lmi_route_takes_the_leaky_decoder_error_limsup_and_all_time_apart(tmp_path):
    """A nonlinear loop (the pendulum with a local Lipschitz region: the ISS-LMI route, its
    envelope and its region invariance): the controller input's y_hat_e bound is the leaky
    decoder functional (filter 10 / (s + 10), Delta = 0.01: (10 + 10 - a) Delta, 0.18 at a = 2,
    against the ideal 2 * 10 Delta), plus sup|K| |Xi(0)| = 10 * 0.9 Delta only in the
    all-time bounds: the LMI's ultimate bound does not move with xi(0), its envelope's b does."""
    def cert_of(keys: str):
        path = tmp_path / "region.toml"
        path.write_text(REGION.read_text(encoding="utf-8").replace("amplitude_ratio = 1\n", keys, 1), encoding="utf-8")
        cert = certify(load_spec(path))
        assert cert.certified
        return _entry(cert)

    ideal = cert_of("amplitude_ratio = 1\n")
    zero = cert_of("amplitude_ratio = 1\nleak = 2.0\n")
    high = cert_of("amplitude_ratio = 1\nleak = 2.0\ninitial_potential = [[0.9, 0], [0.9, 0]]\n")
    np.testing.assert_allclose(ideal.tight.lmi.controller_input.bound, [0.2, 0.2], rtol=1e-6)
    np.testing.assert_allclose(zero.tight.lmi.controller_input.bound, [0.18, 0.18], rtol=1e-6)
    np.testing.assert_allclose(high.tight.lmi.controller_input.bound, [0.18 + 0.09, 0.18 + 0.09], rtol=1e-6)
    lmi = {name: next(r.ultimate_bound_xp for r in e.details.routes if r.route == "lmi")
           for name, e in (("zero", zero), ("high", high))}
    assert lmi["high"] == pytest.approx(lmi["zero"], rel=1e-9)
    assert high.envelope.b > zero.envelope.b * 1.2
    assert high.ultimate_bound_xp == zero.ultimate_bound_xp  # the E-box route's limsup: Xi(0) plays no part


def test_thresholds_that_overflow_are_explained_with_the_leaky_functional(tmp_path):
    """Delta = 1e308: no finite bound; the reason gives the spike part per unit Delta of the
    leaky functional (|H + 2 K|_1 = 5.367 on loop T, rigorous), not the E-box's |K'|_1 = 6.596."""
    path = _spec(tmp_path, 2.0)
    path.write_text(path.read_text(encoding="utf-8").replace("thresholds = [0.05]", "thresholds = [1e308]"),
                    encoding="utf-8")
    entry = _entry(certify(load_spec(path)))
    assert entry.ultimate_bound_xp is None
    assert "5.367 x Delta" in entry.details.reason
