"""Hypothesis property tests: PBH checks on constructed random systems, invariance of
zeros, and soundness of kernel integrals and LMI bounds."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tiers import examples

from spikecert.certify.checks import check_pbh, invariant_zeros
from spikecert.certify.kernels import l1_parts
from spikecert.certify.lmi import LMIProblem, search_decay_rate
from spikecert.tolerances import DEFAULT_TOLERANCES as TOL

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

seeds = st.integers(0, 2**32 - 1)


def _orthogonal(rng: np.random.Generator, n: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def _well_conditioned(rng: np.random.Generator, n: int) -> np.ndarray:
    """T = Q1 diag(s) Q2 with s in [0.5, 2]: cond(T) <= 4."""
    return _orthogonal(rng, n) @ np.diag(rng.uniform(0.5, 2.0, n)) @ _orthogonal(rng, n)


def _unstable_block(rng: np.random.Generator, n_u: int) -> np.ndarray:
    """Distinct eigenvalues with Re >= 0, gaps >= 0.3 (one complex pair when n_u >= 2)."""
    eig = np.cumsum(rng.uniform(0.3, 1.0, n_u)) - 0.3
    blocks = []
    k = 0
    if n_u >= 2 and rng.random() < 0.5:
        a, w = eig[0], rng.uniform(0.5, 2.0)
        blocks.append(np.array([[a, w], [-w, a]]))
        k = 2
    blocks += [np.array([[lam]]) for lam in eig[k:]]
    out = np.zeros((n_u, n_u))
    at = 0
    for b in blocks:
        m = b.shape[0]
        out[at:at + m, at:at + m] = b
        at += m
    return out


def _stable_block(rng: np.random.Generator, n_s: int) -> np.ndarray:
    if n_s == 0:
        return np.zeros((0, 0))
    S = rng.standard_normal((n_s, n_s))
    return -np.diag(rng.uniform(0.5, 3.0, n_s)) + 0.3 * (S - S.T)  # Hurwitz: symmetric part < 0


def _blockdiag(*blocks: np.ndarray) -> np.ndarray:
    n = sum(b.shape[0] for b in blocks)
    out = np.zeros((n, n))
    at = 0
    for b in blocks:
        m = b.shape[0]
        out[at:at + m, at:at + m] = b
        at += m
    return out


def _reach_columns(rng, A_u: np.ndarray, m: int) -> np.ndarray:
    """Input rows for the unstable block that reach every mode with margin >= 0.5."""
    n_u = A_u.shape[0]
    B = rng.standard_normal((n_u, m))
    B[:, 0] = np.where(rng.random(n_u) < 0.5, -1.0, 1.0) * rng.uniform(0.5, 2.0, n_u)
    if n_u >= 2 and A_u[0, 1] != 0:  # complex pair block: (1, 0) reaches both states
        B[0, 0], B[1, 0] = 1.0, 0.0
    return B


@settings(max_examples=examples(60), **SETTINGS)
@given(seed=seeds, n_u=st.integers(0, 3), n_s=st.integers(0, 3), m=st.integers(1, 2))
def test_random_stabilizable_and_detectable_systems_pass(seed, n_u, n_s, m):
    if n_u + n_s == 0:
        return
    rng = np.random.default_rng(seed)
    A_u, A_s = _unstable_block(rng, n_u), _stable_block(rng, n_s)
    A = _blockdiag(A_u, A_s)
    B = np.vstack([_reach_columns(rng, A_u, m), rng.standard_normal((n_s, m))])
    C = np.hstack([_reach_columns(rng, A_u.T, m).T, rng.standard_normal((m, n_s))])
    Q = _orthogonal(rng, n_u + n_s)
    A, B, C = Q @ A @ Q.T, Q @ B, C @ Q.T  # PBH singular values are invariant
    stab = check_pbh("plant_stabilizable", A, B, dual=False, tol=TOL)
    det = check_pbh("plant_detectable", A, C, dual=True, tol=TOL)
    assert stab.status == "pass", stab.detail
    assert det.status == "pass", det.detail
    assert stab.margin > 0 and det.margin > 0
    n_tested = len(stab.data.get("modes", []))
    assert n_tested == (n_u - (1 if n_u >= 2 and A_u[0, 1] != 0 else 0))  # a conjugate pair is tested once


@settings(max_examples=examples(60), **SETTINGS)
@given(seed=seeds, n_rest=st.integers(1, 4), lam=st.floats(0.0, 3.0), p=st.integers(1, 3))
def test_unobservable_unstable_mode_fails_detectability(seed, n_rest, lam, p):
    """A = blockdiag(lam, A_rest), C = (0, C_rest), then a random well-conditioned similarity."""
    rng = np.random.default_rng(seed)
    A = _blockdiag(np.array([[lam]]), rng.standard_normal((n_rest, n_rest)))
    C = np.hstack([np.zeros((p, 1)), rng.standard_normal((p, n_rest))])
    T = _well_conditioned(rng, n_rest + 1)
    Ti = np.linalg.inv(T)
    A2, C2 = T @ A @ Ti, C @ Ti
    det = check_pbh("plant_detectable", A2, C2, dual=True, tol=TOL)
    assert det.status == "fail", det.detail
    bad = [m for m in det.data["modes"] if m["sigma_min"] <= m["threshold"]]
    assert any(abs(m["eigenvalue"] - lam) < 1e-6 * max(1.0, np.abs(A2).max()) for m in bad)
    # the dual statement: an unreachable unstable mode fails stabilizability
    stab = check_pbh("plant_stabilizable", A2.T, C2.T, dual=False, tol=TOL)
    assert stab.status == "fail"


@settings(max_examples=examples(40), **SETTINGS)
@given(seed=seeds, z1=st.floats(-5, 5), z2=st.floats(-5, 5))
def test_zeros_are_invariant_under_similarity(seed, z1, z2):
    rng = np.random.default_rng(seed)
    # numerator (s - z1)(s - z2) over (s + 1)(s + 2)(s + 3), in a random basis
    M = np.array([[1, 1, 1], [5, 4, 3], [6, 3, 2]], dtype=float)
    c = np.linalg.solve(M, np.array([1.0, -(z1 + z2), z1 * z2]))
    A, B, C = np.diag([-1.0, -2.0, -3.0]), np.ones((3, 1)), c[None, :]
    T = _well_conditioned(rng, 3)
    Ti = np.linalg.inv(T)
    z = np.sort_complex(invariant_zeros(T @ A @ Ti, T @ B, C @ Ti))
    expected = np.sort_complex(np.array([z1, z2], dtype=complex))
    if abs(z1 - z2) < 1e-3 or min(abs(z1 - p) for p in (-1, -2, -3)) < 1e-3 \
            or min(abs(z2 - p) for p in (-1, -2, -3)) < 1e-3:
        return  # (near) pole-zero cancellation or double zero: ill-conditioned, skip
    np.testing.assert_allclose(z, expected, rtol=1e-6, atol=1e-6)


@settings(max_examples=examples(12), **SETTINGS)
@given(seed=seeds, n=st.integers(1, 3))
def test_l1_parts_signed_integral_and_soundness(seed, n):
    """pos - neg = int K = C (-A)^-1 B exactly; pos, neg >= 0; pos + neg >= |int K|."""
    rng = np.random.default_rng(seed)
    A = _stable_block(rng, n)
    B, C = rng.standard_normal((n, 2)), rng.standard_normal((2, n))
    pos, neg = l1_parts(A, B, C)
    signed = C @ np.linalg.solve(-A, B)
    scale = np.abs(pos) + np.abs(neg)
    np.testing.assert_allclose(pos - neg, signed, rtol=0, atol=1e-7 * scale.max() + 1e-12)
    assert np.all(pos >= 0) and np.all(neg >= 0)
    assert np.all(pos + neg >= np.abs(signed) - 1e-12)


@settings(max_examples=examples(15), **SETTINGS)
@given(seed=seeds, n=st.integers(1, 3))
def test_lmi_bound_dominates_every_steady_state_sinusoid(seed, n):
    """A sound bound on limsup |x| for |v| <= 1 is at least sigma_max(G(jw)) at every w."""
    rng = np.random.default_rng(seed)
    A = _stable_block(rng, n)
    B = rng.standard_normal((n, 1))
    search = search_decay_rate(LMIProblem(A, [], [B], np.eye(n)), 2 * -np.max(np.linalg.eigvals(A).real))
    assert search.verified
    bound = np.sqrt(search.best.bound_sq(np.ones(1)))
    for w in np.concatenate([[0.0], np.geomspace(1e-2, 1e2, 41)]):
        G = np.linalg.solve(1j * w * np.eye(n) - A, B)
        assert np.linalg.norm(G) <= bound * (1 + 1e-9)
    # and the LMI matrix really is negative definite at the returned point
    assert search.best.max_eig <= -search.best.slack


@settings(max_examples=examples(8), **SETTINGS)
@given(seed=seeds)
def test_certify_rejects_a_random_undetectable_plant(seed, make_loop):
    """End to end: an unobservable unstable plant mode fails plant_detectable (and no
    LTI output feedback can save the loop)."""
    from spikecert.certify import certify

    rng = np.random.default_rng(seed)
    A = _blockdiag(np.array([[rng.uniform(0.0, 2.0)]]), -np.diag(rng.uniform(0.5, 2.0, 1)))
    C = np.array([[0.0, 1.0]])
    T = _well_conditioned(rng, 2)
    Ti = np.linalg.inv(T)
    loop = make_loop(T @ A @ Ti, T @ np.ones((2, 1)), C @ Ti, [[-10.0]], [[10.0]], [[1.0]], D_c=[[-1.0]])
    cert = certify(loop)
    failed = {c.id for c in cert.failed()}
    assert not cert.certified
    assert {"plant_detectable", "augmented_detectable", "iss_lmi"} <= failed
