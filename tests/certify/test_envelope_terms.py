"""The certified envelope family (THEORY 4.1): the semigroup candidates at prescribed
decay rates (kernels.semigroup_bounds), the LTI family of routes.lti_envelope_family,
the LMI family of the decay-rate search, and the dwell time from t = 0 that follows.
Every term is compared with the exact ||C exp(At)|| (expm on a fine grid, or in closed
form): a term below it anywhere would be a soundness bug."""

from __future__ import annotations

import math

import numpy as np
import pytest
from memo import certified
from scipy.linalg import expm

from spikecert.cases import Envelope
from spikecert.certify import routes
from spikecert.certify.kernels import semigroup_bounds
from spikecert.certify.lmi import LMIProblem, LMISearch, LMISolution, search_decay_rate
from spikecert.certify.result import Certificate
from spikecert.linalg import spectral_abscissa
from spikecert.spec import load_spec
from spikecert.tolerances import DEFAULT_TOLERANCES

#: expm on a grid has its own rounding (~1e-15 relative to the peak): a term may not be
#: below the exact norm by more than this.
EXPM_REL = 1e-10


def _jordan_norm(t: np.ndarray, a: float, m: float) -> np.ndarray:
    """||exp(At)|| for A = [[-a, m], [0, -a]]: exp(-a t) ||[[1, m t], [0, 1]]||, and the
    norm of [[1, x], [0, 1]] is (|x| + sqrt(x^2 + 4)) / 2."""
    x = m * t
    return np.exp(-a * t) * (np.abs(x) + np.sqrt(x * x + 4)) / 2


def test_rate_candidates_bound_a_jordan_block_and_are_tight():
    """Each rate candidate c exp(-sigma t) lies above the closed-form norm for all t, and
    c is within 6 % of the least valid constant sup_t ||exp(At)|| exp(sigma t): the grid
    step's exp(mu h) = exp(tol.semigroup_step_lognorm) = 1.051 (and rounding) is all it
    loses."""
    a, m = 1.0, 50.0
    A = np.array([[-a, m], [0.0, -a]])
    rates = [0.1, 0.3, 0.5, 0.7]  # 0.9 would need tau ~ 60 (50 t exp(-0.1 t) <= 1): beyond the grid
    plain = semigroup_bounds(A)
    cands = semigroup_bounds(A, rates=rates)
    assert cands[:len(plain)] == plain  # the default candidates are unchanged
    extra = cands[len(plain):]
    assert [s for _, s in extra] == rates  # a candidate for every rate (the grid reaches far enough)
    t = np.concatenate([np.linspace(0.0, 5.0, 50001), np.linspace(5.0, 400.0, 40001)])
    exact = _jordan_norm(t, a, m)
    for c, sigma in extra:
        assert np.all(c * np.exp(-sigma * t) >= exact * (1 - EXPM_REL)), (c, sigma)
        least = float(np.max(exact * np.exp(sigma * t)))
        assert c <= math.exp(DEFAULT_TOLERANCES.semigroup_step_lognorm) * 1.01 * least, (c, sigma, least)
    best_plain_at_10 = min(c * math.exp(-s * 10.0) for c, s in plain)
    best_rate_at_10 = min(c * math.exp(-s * 10.0) for c, s in extra)
    assert best_rate_at_10 < 0.2 * best_plain_at_10
    assert best_rate_at_10 <= 3.0 * float(_jordan_norm(np.array([10.0]), a, m)[0])


def test_a_rate_no_grid_point_reaches_gives_no_candidate():
    """sigma close to alpha for a Jordan block: q exp(sigma tau) <= 1 needs tau beyond
    the grid (the candidate would be unbounded); none is returned, none invented."""
    A = np.array([[-1.0, 50.0], [0.0, -1.0]])
    plain = semigroup_bounds(A)
    assert semigroup_bounds(A, rates=[0.9, 0.999, 0.0, -1.0]) == plain


@pytest.mark.parametrize("seed", range(6))
def test_rate_candidates_bound_random_non_normal_kernels(seed):
    """A = V (D + N) V^-1 with a random strictly upper triangular N (non-normal) and
    ill-conditioned V; C random: every candidate is above ||C exp(At)|| at 700 times."""
    rng = np.random.default_rng([20261220, seed])
    n = int(rng.integers(2, 6))
    D = np.diag(-rng.uniform(0.3, 3.0, size=n))
    N = np.triu(rng.normal(scale=rng.uniform(1, 30), size=(n, n)), 1)
    V = np.eye(n) + rng.normal(scale=0.5, size=(n, n))
    A = V @ (D + N) @ np.linalg.inv(V)
    C = rng.normal(size=(int(rng.integers(1, n + 1)), n))
    alpha = -spectral_abscissa(A)
    rates = [f * alpha for f in np.linspace(0.05, 0.95, 10)]
    cands = semigroup_bounds(A, C, alpha=alpha, rates=rates)
    assert len(cands) > len(semigroup_bounds(A, C, alpha=alpha))
    t = np.concatenate([np.linspace(0.0, 3.0 / alpha, 400), np.linspace(3.0 / alpha, 60.0 / alpha, 300)])
    exact = np.array([np.linalg.norm(C @ expm(A * s), 2) for s in t])
    cs = np.array(cands)
    below = cs[:, :1] * np.exp(-cs[:, 1:] * t[None, :]) < exact[None, :] * (1 - EXPM_REL)
    assert not below.any(), (seed, cs[below.any(axis=1)])


@pytest.fixture(scope="module")
def cart():
    study = load_spec(__import__("pathlib").Path(__file__).parents[2] / "examples" / "cart_pendulum.toml")
    low = study.loops[0].lower()
    blk = low.linear_blocks()
    return study, blk["A"], blk["C_xp"]


def test_lti_family_keeps_the_primary_and_is_tight(cart):
    """The primary pair is lti_envelope's (tightest at t_ref = 9: the certificate's
    c, sigma stay comparable); at most FAMILY_MAX_TERMS further pairs; every pair bounds
    the exact ||C exp(At)||; the family is within 1.5x of it where the transient lives
    (0.25 <= t <= 3) and within 10x up to t = 9, where the primary alone is 3660 at t = 0
    and 39x loose at t = 9."""
    _, A, C = cart
    tol = DEFAULT_TOLERANCES
    primary, further = routes.lti_envelope_family(A, C, 9.0, tol)
    assert primary == routes.lti_envelope(A, C, 9.0, tol)
    assert 1 <= len(further) <= routes.FAMILY_MAX_TERMS
    assert all(s > 0 for _, s in further)
    t = np.linspace(0.0, 15.0, 1501)
    exact = np.array([np.linalg.norm(C @ expm(A * s), 2) for s in t])
    env = Envelope(primary[0], primary[1], 0.0, terms=tuple((c, s, 0.0) for c, s in further))
    for c, s, _ in env.family:
        assert np.all(c * np.exp(-s * t) >= exact * (1 - EXPM_REL)), (c, s)
    fam = np.asarray(env.at(t, 1.0))
    ratio = fam / exact
    assert np.all(fam <= np.asarray(Envelope(*primary, 0.0).at(t, 1.0)))
    assert ratio[(t >= 0.25) & (t <= 3.0)].max() <= 1.5
    assert ratio[t <= 9.0].max() <= 16.0  # t = 0: ||C|| = 1 against the transient peak 14.3
    assert ratio[(t >= 0.25) & (t <= 9.0)].max() <= 10.0
    assert fam[0] <= 1.15 * exact.max()  # a nonincreasing bound cannot go below the peak


def test_certificate_carries_the_family_and_its_dwell_time(cart):
    """Every LTI case: the family shares the case's b, its primary term is unchanged, its
    value at a few times is in details, it survives the JSON round trip, and the dwell time
    from t = 0 is Delta / sup|y| with sup over t of the family on |y| (its value at t = 0:
    every sigma_k > 0) or each output's own envelope where smaller (tight["y_reach_all"]),
    far above the primary term's."""
    study, A, C = cart
    cert = certified(study)  # the session's memo (tests/memo.py)
    assert cert.passed
    back = Certificate.from_dict(cert.to_dict())
    r0 = cert.info["initial_deviation_max"]
    low = study.loops[0].lower()
    rows = np.linalg.norm(low.C_p, axis=1)
    w_sup = np.array([0.002, 0.001])  # the noise amplitudes of the spec
    c0, s0 = routes.lti_envelope(A, C, 9.0, DEFAULT_TOLERANCES)
    for b, b2 in zip(cert.bounds, back.bounds):
        env = b.envelope
        assert b2.envelope == env and env.terms
        assert (env.c, env.sigma) == (c0, s0)
        assert {bk for _, _, bk in env.family} == {env.b}
        assert all(s > 0 for _, s, _ in env.family)
        fam = b.details.envelope_family
        assert fam.terms == len(env.family) and fam.x0_norm == r0
        np.testing.assert_array_equal(fam.family, [float(env.at(t, r0)) for t in fam.times])
        assert fam.family[0] - env.b < 0.01 * (fam.primary[0] - env.b)  # the transient part at t = 0
        if b.continuous:
            continue
        th = np.asarray(b.threshold.array)
        reach = np.minimum(rows * float(env.at(0.0, r0)), b.tight.y_reach_all)
        assert np.all(reach < rows * float(env.at(0.0, r0)))  # the outputs' envelopes are tighter here
        sup_y = reach + w_sup
        want = np.stack([th[:, 0] / np.maximum(0, low.y0 + sup_y), th[:, 1] / np.maximum(0, -low.y0 + sup_y)], 1)
        np.testing.assert_allclose(b.dwell_time_from_t0, want, rtol=1e-12)
        old = th[:, 0] / (rows * (env.c * r0 + env.b) + w_sup)
        assert np.all(np.asarray(b.dwell_time_from_t0)[:, 0] > 50 * old)


def test_family_sup_is_the_value_at_zero_and_skips_growing_terms():
    env = dict(c=10.0, sigma=1.0, b=0.5, terms=[(2.0, 0.5, 1.0), (0.1, -0.5, 0.0), (0.0, -2.0, 0.2)])
    # (0.1, -0.5, 0) grows without bound: ignored; (0, -2, 0.2) is the constant 0.2 at r0 = 0 ... and always
    assert routes._family_sup(env, 1.0) == pytest.approx(0.2)
    assert routes._family_sup(dict(c=10.0, sigma=1.0, b=0.5, terms=[(2.0, 0.5, 1.0)]), 1.0) == pytest.approx(3.0)
    assert routes._family_sup(dict(c=10.0, sigma=-1.0, b=0.5), 1.0) == math.inf
    assert routes._family_sup(dict(c=10.0, sigma=-1.0, b=0.5), 0.0) == 0.5


def _solution(lam: float, c: float, b: float, verified: bool = True) -> LMISolution:
    # output_gain * p_max = c^2; bound_sq(w = 1) = output_gain * mu / lam = b^2
    return LMISolution(lam=lam, verified=verified, solver_status="optimal", message="", P=np.eye(1),
                       tau=np.zeros(0), mu=np.array([b * b * lam]), output_gain=1.0, p_max=c * c)


def test_lmi_family_takes_every_verified_solution_that_can_be_the_minimum():
    """The primary term is the one smallest at t_ref (as before); further terms are the
    other verified solutions, minus those dominated (no smaller c or b, no larger sigma)
    and those with b below the primary's; an unverified solution never enters, however
    good it looks."""
    tried = (
        _solution(0.4, 70.0, 0.5),    # primary at t_ref = 9 for r0 = 12
        _solution(0.1, 30.0, 2.0),    # small c: smallest early
        _solution(0.05, 80.0, 3.0),   # dominated by the primary (larger c and b, slower)
        _solution(1.0, 1.0, 0.01, verified=False),  # would dominate everything: not verified
        _solution(0.8, 2000.0, 0.6),  # fast, large c: smallest late
        _solution(0.9, 3000.0, 0.4),  # b below the primary's: left out (b stays the family's offset)
    )
    transient = (
        _solution(0.4, 8.0, 3.0),     # a transient solution: small c, larger b
        _solution(0.4, 0.5, 0.01, verified=False),  # not verified: never a term
    )
    an = type("An", (), dict(r0=12.0, t_ref=9.0))()
    env = routes._tightest_envelope(LMISearch(best=tried[0], tried=tried), np.ones(1), an)
    assert (env["c"], env["sigma"], env["b"]) == pytest.approx((70.0, 0.2, 0.5))
    got = np.array(sorted(env["terms"]))
    np.testing.assert_allclose(got, [(30.0, 0.05, 2.0), (2000.0, 0.4, 0.6)], rtol=1e-12)
    # the transient solutions join as terms, never as the primary term (that stays the
    # search's choice at t_ref), and only when verified
    env = routes._tightest_envelope(LMISearch(best=tried[0], tried=tried), np.ones(1), an, transient)
    assert (env["c"], env["sigma"], env["b"]) == pytest.approx((70.0, 0.2, 0.5))
    got = np.array(sorted(env["terms"]))
    np.testing.assert_allclose(got, [(8.0, 0.2, 3.0), (30.0, 0.05, 2.0), (2000.0, 0.4, 0.6)], rtol=1e-12)


def test_transient_solutions_trade_b_for_c_and_bound_the_semigroup():
    """x' = A x + v with a non-normal A: the decay-rate search minimises b; the transient
    solutions of the same LMI have a smaller c (and a larger b), every one re-verified,
    and each c exp(-lambda t / 2) is above the exact ||exp(At)|| (the v = 0 part of the
    envelope)."""
    A = np.array([[-1.0, 8.0], [0.0, -2.0]])
    prob = LMIProblem(A, [], [np.eye(2)], np.eye(2))
    search = search_decay_rate(prob, 2.0)
    assert search.verified
    best = search.best
    sols = routes.transient_solutions(prob, search, np.ones(1))
    assert len(sols) >= 6 and all(s.verified and s.max_eig <= -s.slack for s in sols)
    c_best = math.sqrt(best.output_gain * best.p_max)
    cs = [math.sqrt(s.output_gain * s.p_max) for s in sols]
    bs = [math.sqrt(s.bound_sq(np.ones(1))) for s in sols]
    assert min(cs) < 0.7 * c_best
    assert all(b >= math.sqrt(best.bound_sq(np.ones(1))) * (1 - 1e-6) for b in bs)
    t = np.linspace(0.0, 20.0, 2001)
    exact = np.array([np.linalg.norm(expm(A * s), 2) for s in t])
    for s, c in zip(sols, cs):
        assert np.all(c * np.exp(-s.lam / 2 * t) >= exact * (1 - EXPM_REL))
