"""The clamped refractory encoder certified (THEORY 9.1.4): the lost charge as an error
term with its window sums, the all-time bound of the encoded rows a fixed point closed
from the initial set (Lemma 9.0.2, ``certify.linkterms.close_fixed_point``), the limsup
iterated down from it, the check refractory_clamp_closes gating the bounds.

On THEORY 9's loop T (both neurons counted) the judge's figures of 9.11 are 1.133 / 0.539
(5 ms, r0 0.32) and 1.253 / 0.694 (10 ms, r0 0.076), from fine-grid L1 norms and the exact
sup_t ||exp(At)|| of the initial set's peak term; the certificate's rigorous cells and its
semigroup bound of the peak term (1.066 against the exact 1.008) give 1.163 / 0.537 and
1.231 / 0.690 (brute-force window sums on a 1e-5 grid are below the certificate's, test
below), with certified initial radii 0.629 and 0.078 (the judge's 0.637 and 0.076).  With
the exact peak term the certificate's all-time bounds would be 1.125 and 1.167: the rest of
the gap is the judge's grid sums, about 1 % above the certificate's rigorous ones (its
limsup figures, without a peak term, are 0.539 / 0.694 against 0.537 / 0.690).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from spikecert.certify import certify
from spikecert.certify.limsup import spaced_kernel, window_integrals, window_sums
from spikecert.certify.linkterms import close_fixed_point
from spikecert.certify.routes import ROUTES
from spikecert.spec import load_spec
from spikecert.tolerances import Tolerances

LOOP_T = Path(__file__).resolve().parent / "specs" / "refractory_loop_t.toml"
KEYS = 'refractory = 0.01\nrefractory_mode = "postpone"\n'
ICS = "initial_conditions = [[1], [-1], [0.5], [-0.5]]"
A_T = np.array([[1.0, -4.0], [20.0, -20.0]])  # loop T closed (x, x_f)
B_E = np.array([[0.0], [20.0]])


def _spec(tmp_path: Path, tau: float, r0: float | None, *, extra: str = "", keys: str = "") -> Path:
    text = LOOP_T.read_text(encoding="utf-8")
    text = text.replace(KEYS, f'refractory = {tau!r}\nrefractory_mode = "clamp"\n{keys}', 1)
    if r0 is None:  # no [simulation] table: no initial set
        text = text[:text.index("[simulation]")]
    else:
        text = text.replace(ICS, f"initial_conditions = [[{r0!r}], [{-r0!r}]]", 1)
    path = tmp_path / f"clamp_{tau}_{r0}.toml"
    path.write_text(text + extra, encoding="utf-8")
    return path


def _certify(tmp_path, tau, r0, **kw):
    return certify(load_spec(_spec(tmp_path, tau, r0, **kw)))


def _check(cert, check_id="refractory_clamp_closes"):
    (res,) = [c for c in cert.checks if c.id == check_id]
    return res


def _entry(cert):
    (entry,) = [b for b in cert.bounds if not b.continuous]
    return entry


@pytest.mark.parametrize("tau, r0, y_all, y_lim, radius", [
    (0.005, 0.32, 1.1628, 0.5367, 0.6287),
    (0.01, 0.076, 1.2307, 0.6899, 0.0781),
])
def test_theory_9_11_loop_t_clamped_certifies_with_its_fixed_point(tmp_path, tau, r0, y_all, y_lim, radius):
    cert = _certify(tmp_path, tau, r0)
    assert cert.certified, [(c.id, c.status, c.detail) for c in cert.checks if c.status == "fail"]
    res = _check(cert)
    entry = _entry(cert)
    lost = entry.details.ebox.lost_charge
    assert res.status == "pass" and lost.closed and lost.rounds > 1
    np.testing.assert_allclose(lost.y_all, [y_all], rtol=2e-4)
    np.testing.assert_allclose(lost.y_limsup, [y_lim], rtol=2e-4)
    assert lost.certified_radius == pytest.approx(radius, rel=2e-3)
    assert res.margin == pytest.approx(lost.certified_radius / r0 - 1, rel=1e-12)
    # the bounds carry the lost charge: the ultimate bound is the limsup iterate on x (S = C_xp = x),
    # above the ideal one (0.462 in THEORY 9); the envelope's b adds the lost charge at the all-time Y
    assert entry.ultimate_bound_xp == pytest.approx(lost.y_limsup[0], rel=1e-9)
    assert entry.ultimate_bound_xp > 0.462
    assert entry.envelope.b == pytest.approx(entry.tight.ebox.x_p_noise_sup[0] + entry.tight.ebox.x_p_disturbance_sup[0]
                                             + entry.tight.ebox.x_p_spike_part[0] + lost.x_p_all[0]
                                             + entry.tight.ebox.x_p_equilibrium_offset_sup[0], rel=1e-9)
    # dwell times tau_r + Delta / Y at the clamp's Y (all-time from t = 0, limsup once the transient decayed)
    # (from t = 0 the smaller of Y_all and the envelope family's sup at r0, which carries the lost charge too)
    dwell = np.asarray(entry.dwell_time_from_t0)
    assert np.all(dwell >= tau + 0.05 / lost.y_all[0]) and np.all(dwell <= tau + 0.05 / (0.99 * lost.y_all[0]))
    np.testing.assert_allclose(entry.min_interspike_time, [[tau + 0.05 / y_lim] * 2], rtol=2e-4)
    # the refinements of THEORY 4.2 are refused with the reason, and the ideal seed constants not printed
    assert not entry.details.ebox.limsup_refinement.applied
    assert "does not charge linearly" in entry.details.ebox.limsup_refinement.reason
    assert entry.seed == {} and entry.tight.spike_errors == ()


def test_the_fixed_point_fails_at_20_ms_with_the_computed_reason(tmp_path):
    cert = _certify(tmp_path, 0.02, 0.01)
    res = _check(cert)
    assert res.status == "fail" and "diverged after" in res.detail and "has no bound" in res.detail
    assert not cert.certified and not cert.bounds_certified
    entry = _entry(cert)
    assert entry.ultimate_bound_xp is None and entry.envelope is None
    assert entry.details.ebox.lost_charge.status == "diverged"
    assert "does not close" in entry.details.reason


def test_just_outside_the_certified_radius_fails_and_just_inside_passes(tmp_path):
    radius = _check(_certify(tmp_path, 0.005, 0.32)).data["cases"][0]["certified_radius"]
    inside = _certify(tmp_path, 0.005, radius)
    assert inside.certified and _check(inside).status == "pass"
    # the bisection's upper end (radius + 1 / 2^14 of the bracket) does not close; 1 % above neither
    outside = _certify(tmp_path, 0.005, radius * 1.01)
    res = _check(outside)
    assert res.status == "fail" and not outside.certified
    assert _entry(outside).ultimate_bound_xp is None


def test_without_initial_conditions_there_is_no_fixed_point_and_no_bound(tmp_path):
    cert = _certify(tmp_path, 0.005, None)
    assert not cert.certified
    res = _check(cert)
    assert res.status == "fail" and "no initial conditions" in res.detail
    assert _entry(cert).ultimate_bound_xp is None


def test_the_lmi_route_refuses_a_clamped_encoder_with_the_reason(tmp_path):
    """A nonlinear loop would run the LMI route, whose input bound has no lost charge: it
    refuses the clamp (the E-box route refuses a clamp on a loop that is not LTI too)."""
    low = load_spec(_spec(tmp_path, 0.005, 0.32)).loops[0].lower()
    why = ROUTES["lmi"].refuses(type("An", (), {"lti": False, "low": low})())
    assert why is not None and "clamped refractory encoder" in why and "not implemented" in why


def test_the_postpone_kind_is_not_refused_by_the_lmi_route(tmp_path):
    text = LOOP_T.read_text(encoding="utf-8")
    low = load_spec(_write(tmp_path, text)).loops[0].lower()
    fake = type("An", (), {"lti": False, "low": low})()
    assert ROUTES["lmi"].refuses(fake) is None


def _write(tmp_path, text):
    path = tmp_path / "t.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_certificate_document_keeps_the_lost_charge(tmp_path):
    from spikecert.certify import Certificate

    cert = _certify(tmp_path, 0.005, 0.32)
    back = Certificate.from_dict(cert.to_dict())
    lost, again = _entry(cert).details.ebox.lost_charge, _entry(back).details.ebox.lost_charge
    assert again.status == "closed" and again.rounds == lost.rounds
    np.testing.assert_array_equal(again.y_all, lost.y_all)
    assert again.certified_radius == lost.certified_radius


# ------------------------------------------------------------------- the pieces


def test_close_fixed_point_closes_a_contraction_and_refuses_the_rest():
    a = np.array([1.0, 2.0])
    fp = close_fixed_point(lambda Y: a + 0.5 * Y[::-1], a, 1e-7)
    assert fp.closed and fp.margin > 0
    np.testing.assert_allclose(fp.bound, [2.0 / 0.75, 2.5 / 0.75], rtol=1e-6)
    assert np.all(fp.bound < fp.Y)
    diverged = close_fixed_point(lambda Y: a + 1.5 * Y, a, 1e-7)  # gain above 1: no fixed point
    assert not diverged.closed and diverged.status == "diverged" and diverged.bound is None
    linear = close_fixed_point(lambda Y: a + Y, a, 1e-7)  # gain 1: grows by a each round, never settles
    assert linear.status == "not converged" and linear.bound is None
    slow = close_fixed_point(lambda Y: a + (1 - 1e-6) * Y, a, 1e-7)  # converges slower than the rounds allow
    assert not slow.closed and slow.status in ("not converged", "diverged")
    flat = close_fixed_point(lambda Y: np.maximum(Y, a), a, 1e-7)  # Phi(Y) = Y: never strict
    assert not flat.closed


@pytest.mark.parametrize("tau, Y", [(0.005, 1.16), pytest.param(0.01, 1.16, marks=pytest.mark.slow),
                                    pytest.param(0.005, 0.3, marks=pytest.mark.slow),
                                    pytest.param(0.01, 0.3, marks=pytest.mark.slow)])
def test_window_sums_bound_the_brute_force_sums_from_above_and_closely(tau, Y):
    """Sigma(K; tau, tau + Delta / Y) of loop T's kernel: a dynamic program over window
    starts on a 1e-5 grid (a lower estimate of the supremum up to the grid) is below the
    certificate's cell bound, which is within 2 % of it."""
    tol = Tolerances()
    S = np.array([[1.0, 0.0]])
    sk = spaced_kernel(A_T, B_E, S, tol, step=tau / 32)
    ours = window_sums(sk, window_integrals(sk, tau), tau, tau + 0.05 / Y, 0)[0]
    h = 1e-5
    E = expm(A_T * h)
    X = B_E.copy()
    K = np.empty(int(6.0 / h))
    for k in range(K.size):
        K[k] = abs((S @ X)[0, 0])
        X = E @ X
    cs = np.concatenate([[0.0], np.cumsum(K) * h])
    mw = int(round(tau / h))
    starts = np.arange(-mw, K.size - mw)
    F = cs[np.clip(starts + mw, 0, K.size)] - cs[np.clip(starts, 0, K.size)]
    gap = int(math.ceil((tau + 0.05 / Y) / h))
    V = np.zeros(F.size + 1)
    for j in range(F.size):
        V[j + 1] = max(V[j], F[j] + (V[j + 1 - gap] if j + 1 >= gap else 0.0))
    assert V[-1] <= ours <= 1.02 * V[-1]


def test_window_sums_refuse_overlapping_windows():
    sk = spaced_kernel(A_T, B_E, np.array([[1.0, 0.0]]), Tolerances(), step=1e-4)
    f = window_integrals(sk, 0.01)
    assert np.isinf(window_sums(sk, f, 0.01, 0.005, 0)).all()


def test_theory_9_11_offset_loop_o_loses_its_fraction_and_certifies(tmp_path):
    """Loop O (T with y = x + 1, u = -4 (x_f - 1)) at 5 ms, |x(0)| <= 0.2 with the filter at
    rest: only the positive neuron fires (Y^- = 0), the lost fraction 1 * 5e-3 / (0.05 +
    5e-3) = 9.09 % is printed; the judge's 1.293 / 0.861 (9.11) against the certificate's
    1.296 / 0.850 (fine-grid against rigorous cells)."""
    text = LOOP_T.read_text(encoding="utf-8").replace(KEYS, 'refractory = 0.005\nrefractory_mode = "clamp"\n', 1)
    text = text.replace("C = [[1]]\n", "C = [[1]]\ny0 = [1]\n", 1).replace("D = [[-4]]\n", "D = [[-4]]\nu0 = [4]\n", 1)
    text = text.replace(ICS, "initial_conditions = [[0.2], [-0.2]]\nx_f0 = 1", 1)
    cert = certify(load_spec(_write(tmp_path, text)))
    assert cert.certified
    res = _check(cert)
    assert res.data["lost_fraction"] == {"1": pytest.approx(0.005 / 0.055, rel=1e-12)}
    assert "lost fraction at the offset s_1: 0.0909" in res.detail
    lost = _entry(cert).details.ebox.lost_charge
    assert lost.initial_radius == pytest.approx(0.2, rel=1e-12)
    np.testing.assert_allclose(lost.y_all, [1.2961], rtol=2e-4)
    np.testing.assert_allclose(lost.y_limsup, [0.8503], rtol=2e-4)
    assert np.isfinite(_entry(cert).dwell_time_from_t0[0][1]) and _entry(cert).dwell_time_from_t0[0][1] > 0.1


def test_a_zero_refractory_period_in_clamp_mode_is_the_ideal_certificate(tmp_path):
    clamp = _certify(tmp_path, 0.0, 0.32)
    text = LOOP_T.read_text(encoding="utf-8").replace(KEYS, "", 1).replace(ICS, "initial_conditions = [[0.32], "
                                                                                "[-0.32]]", 1)
    ideal = certify(load_spec(_write(tmp_path, text)))
    assert clamp.certified and _check(clamp).status == "pass"
    # no window, no lost charge: the ideal E-box numbers (the ideal's ultimate bound may be refined, THEORY 4.2)
    assert _entry(clamp).envelope.b == pytest.approx(_entry(ideal).envelope.b, rel=1e-12)
    assert _entry(clamp).ultimate_bound_xp >= _entry(ideal).ultimate_bound_xp
    np.testing.assert_allclose(_entry(clamp).details.ebox.lost_charge.x_p_all, [0.0])
