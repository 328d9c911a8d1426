"""ISS Lyapunov LMIs (THEORY section 4): analytic bounds, re-verification, and the rule
that a solver's status is never trusted on its own."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from spikecert.certify.lmi import LMIProblem, search_decay_rate


def original_lmi_matrix(A, channels, inputs, sol) -> np.ndarray:
    """The LMI matrix of THEORY section 4 in the *original* coordinates at a solution."""
    P = sol.P
    n = A.shape[0]
    top = A.T @ P + P @ A + sol.lam * P
    for (g, h, L), tau in zip(channels, sol.tau):
        top = top + tau * L**2 * np.outer(h, h)
    cols = [P @ np.reshape(g, (-1, 1)) for g, _, _ in channels] + [P @ B for B in inputs]
    diag = [-np.array([[t]]) for t in sol.tau] + [-m * np.eye(B.shape[1]) for m, B in zip(sol.mu, inputs)]
    size = n + sum(c.shape[1] for c in cols)
    M = np.zeros((size, size))
    M[:n, :n] = top
    at = n
    for c, d in zip(cols, diag):
        w = c.shape[1]
        M[:n, at:at + w] = c
        M[at:at + w, :n] = c.T
        M[at:at + w, at:at + w] = d
        at += w
    return (M + M.T) / 2


# --------------------------------------------------------------------------- analytic cases


def test_unit_decay_bound_is_exact():
    """x' = -x + v, |v| <= 1: limsup |x| <= 1 exactly; with P = p I the LMI gives
    bound^2 = 1 / (lambda (2 - lambda)), minimal (= 1) at lambda = 1."""
    prob = LMIProblem(-np.eye(2), [], [np.eye(2)], np.eye(2))
    sol = prob.solve(1.0)
    assert sol.verified and sol.solver_status == "optimal"
    assert sol.max_eig <= -sol.slack < 0
    bound = np.sqrt(sol.bound_sq(np.ones(1)))
    assert 1.0 <= bound <= 1.0 + 1e-3  # never below the true worst case
    for lam in (0.25, 0.5, 1.5):
        s = prob.solve(lam)
        assert s.verified
        exact = 1.0 / (lam * (2 - lam))
        assert exact <= s.bound_sq(np.ones(1)) <= exact * (1 + 1e-3)


def test_decay_rate_search_finds_the_minimiser():
    prob = LMIProblem(-np.eye(2), [], [np.eye(2)], np.eye(2))
    search = search_decay_rate(prob, 2.0)
    assert search.verified
    assert search.best.lam == pytest.approx(1.0, rel=0.05)
    assert 1.0 <= search.best.bound_sq(np.ones(1)) <= 1.0 + 1e-3
    assert all(s.lam < 2.0 for s in search.tried)


def test_input_weights_scale_the_bound():
    prob = LMIProblem(-np.eye(1), [], [np.eye(1), np.eye(1)], np.eye(1))
    sol = search_decay_rate(prob, 2.0, weights=np.array([4.0, 9.0])).best
    # two inputs of sizes 2 and 3 through the same channel: limsup |x| <= 5
    assert 5.0 <= np.sqrt(sol.bound_sq(np.array([4.0, 9.0]))) <= 5.0 * (1 + 1e-3)


@pytest.mark.parametrize("L", [0.5, 0.9])
def test_sector_term_s_procedure_is_lossless_in_1d(L):
    """x' = -x + phi(x) + v, |phi(x)| <= L |x|: the worst case phi = L x gives
    x' = -(1 - L) x + v, limsup |x| = 1 / (1 - L) for |v| <= 1."""
    prob = LMIProblem(-np.eye(1), [(np.ones(1), np.ones(1), L)], [np.eye(1)], np.eye(1))
    search = search_decay_rate(prob, 2.0)
    assert search.verified
    bound = np.sqrt(search.best.bound_sq(np.ones(1)))
    assert 1 / (1 - L) <= bound <= (1 / (1 - L)) * (1 + 2e-3)
    assert search.best.lam < 2 * (1 - L)  # the decay rate respects the worst-case sector slope


def test_envelope_constants():
    sol = LMIProblem(-np.diag([1.0, 3.0]), [], [np.eye(2)], np.eye(2)).solve(1.0)
    # |C x|^2 <= output_gain V and lambda_max(P) = p_max
    P = sol.P
    assert sol.p_max == pytest.approx(np.linalg.eigvalsh(P)[-1], rel=1e-8)
    assert sol.output_gain == pytest.approx(np.linalg.eigvalsh(np.linalg.inv(P))[-1], rel=1e-8)
    assert np.linalg.eigvalsh(P - np.eye(2))[0] >= 0  # normalisation P >= C'C


def test_verified_point_satisfies_the_original_lmi_after_scaling():
    """The state is balanced before solving; the returned P (original coordinates) must
    satisfy the original LMI, not only the scaled one."""
    A = np.array([[-1.0, 200.0, 0.0], [-0.01, -2.0, 50.0], [0.0, -0.02, -3.0]])
    channels = [(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), 0.05)]
    inputs = [np.array([[0.0], [0.0], [1.0]]), np.eye(3)]
    prob = LMIProblem(A, channels, inputs, np.eye(3)[:1])
    assert not np.all(prob.scale == 1.0)  # balancing did something
    search = search_decay_rate(prob, 2 * -np.max(np.linalg.eigvals(A).real))
    assert search.verified
    sol = search.best
    M = original_lmi_matrix(A, channels, inputs, sol)
    assert np.linalg.eigvalsh(M)[-1] < 0
    assert np.linalg.eigvalsh(sol.P)[0] > 0


# --------------------------------------------------------------------------- no certificate


def test_marginal_system_has_no_certificate():
    prob = LMIProblem(np.array([[0.0, 1.0], [0.0, 0.0]]), [], [np.eye(2)], np.eye(2))
    for lam in (1e-3, 0.5):
        sol = prob.solve(lam)
        assert not sol.verified
        assert sol.bound_sq(np.ones(1)) == np.inf
    search = search_decay_rate(prob, 0.0)
    assert not search.verified and search.tried == ()
    assert "not Hurwitz" in search.failure_message()


def test_unstable_system_has_no_certificate():
    prob = LMIProblem(np.array([[0.5]]), [], [np.eye(1)], np.eye(1))
    search = search_decay_rate(prob, 1.0)
    assert not search.verified
    assert search.best is None and len(search.tried) > 0


def test_too_large_sector_has_no_certificate():
    # phi = L x with L = 1.2 could make x' = 0.2 x: unstable, so no certificate may exist.
    prob = LMIProblem(-np.eye(1), [(np.ones(1), np.ones(1), 1.2)], [np.eye(1)], np.eye(1))
    assert not search_decay_rate(prob, 2.0).verified


# --------------------------------------------------------------------------- solver status is data


class _Tampered:
    """Stands in for the cvxpy problem: really solves, then alters the returned point."""

    def __init__(self, lmi: LMIProblem, tamper, status: str | None = None, error: bool = False):
        self.lmi, self.real, self.tamper, self._status, self.error = lmi, lmi.problem, tamper, status, error

    def solve(self, **kwargs):
        if self.error:
            raise cp.error.SolverError("simulated failure")
        self.real.solve(**kwargs)
        self.tamper(self.lmi)

    @property
    def status(self):
        return self._status or self.real.status


def _stable_problem() -> LMIProblem:
    A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    return LMIProblem(A, [(np.array([0.0, 1.0]), np.array([1.0, 0.0]), 0.3)], [np.eye(2)], np.eye(2))


def test_untampered_point_verifies(monkeypatch):
    prob = _stable_problem()
    monkeypatch.setattr(prob, "problem", _Tampered(prob, lambda lmi: None))
    assert prob.solve(1.0).verified


@pytest.mark.parametrize("name, tamper", [
    ("P negated", lambda lmi: setattr(lmi.Pv, "value", -lmi.Pv.value)),
    ("P scaled by 1.05", lambda lmi: setattr(lmi.Pv, "value", 1.05 * lmi.Pv.value)),
    ("P plus a random symmetric 10%", lambda lmi: setattr(
        lmi.Pv, "value", lmi.Pv.value + 0.1 * np.linalg.norm(lmi.Pv.value, 2) * np.array([[0.3, 1.0], [1.0, -0.7]]))),
    ("mu halved", lambda lmi: setattr(lmi.muv, "value", 0.5 * lmi.muv.value)),
    ("tau zeroed", lambda lmi: setattr(lmi.tauv, "value", np.zeros_like(lmi.tauv.value))),
])
def test_perturbed_solver_point_is_not_a_certificate(monkeypatch, name, tamper):
    prob = _stable_problem()
    monkeypatch.setattr(prob, "problem", _Tampered(prob, tamper))
    sol = prob.solve(1.0)
    assert sol.solver_status == "optimal"  # the "solver" claims success ...
    assert not sol.verified, name  # ... but the point does not satisfy the LMI
    assert "re-verification failed" in sol.message
    assert sol.bound_sq(np.ones(1)) == np.inf


def test_inaccurate_status_is_never_a_pass_even_with_a_good_point(monkeypatch):
    prob = _stable_problem()
    monkeypatch.setattr(prob, "problem", _Tampered(prob, lambda lmi: None, status=cp.OPTIMAL_INACCURATE))
    sol = prob.solve(1.0)
    assert not sol.verified and sol.solver_status == "optimal_inaccurate"
    assert "not accepted as a certificate" in sol.message


def test_solver_exception_is_a_failed_solve(monkeypatch):
    prob = _stable_problem()
    monkeypatch.setattr(prob, "problem", _Tampered(prob, lambda lmi: None, error=True))
    sol = prob.solve(1.0)
    assert not sol.verified and sol.solver_status == "solver_error"
    assert "Clarabel failed" in sol.message
    search = search_decay_rate(prob, 2.0)
    assert not search.verified and "Clarabel failed" in search.failure_message()


def test_search_ignores_unverified_points(monkeypatch):
    """Even if unverified points had smaller objective values, only verified ones count."""
    prob = _stable_problem()
    calls = {"n": 0}

    def tamper(lmi):
        calls["n"] += 1
        if calls["n"] % 2 and lmi.muv.value is not None:  # every other solve is corrupted
            lmi.muv.value = 0.1 * lmi.muv.value

    monkeypatch.setattr(prob, "problem", _Tampered(prob, tamper))
    search = search_decay_rate(prob, 2.0)
    assert search.verified
    assert all(s.verified for s in search.tried if s is search.best)
    assert any(not s.verified for s in search.tried)


# --------------------------------------------------------------------------- known weaknesses


@pytest.mark.xfail(reason="lmi.py: for a Hurwitz 2x2 system with a large ISS gain (about 5e4) Clarabel reports "
                          "the SDP infeasible at every decay rate of the search (conditioning: P needs an eigenvalue "
                          "spread of about gain^2 and the diagonal balancing cannot equilibrate a triangular A), so "
                          "no certificate is found although one exists; at gain 5e3 several solves are 'optimal' "
                          "but fail re-verification (LTI loops use the exact peak-to-peak route instead)",
                   strict=True)
def test_hurwitz_system_with_large_gain_is_certified():
    A = np.array([[-1.0, 1e5], [0.0, -2.0]])
    search = search_decay_rate(LMIProblem(A, [], [np.eye(2)], np.eye(2)), 2.0)
    assert search.verified


def test_zero_lipschitz_channel_is_certified():
    prob = LMIProblem(-np.eye(1), [(np.ones(1), np.ones(1), 0.0)], [np.eye(1)], np.eye(1))
    search = search_decay_rate(prob, 2.0)
    assert search.verified
    assert np.sqrt(search.best.bound_sq(np.ones(1))) == pytest.approx(1.0, rel=1e-3)


def test_failed_search_is_retried_with_other_solver_settings(monkeypatch):
    """Clarabel's 'Solver failed' on every point: the search is run again with the next
    attempt of SOLVER_ATTEMPTS, whose points are re-verified like any other."""
    prob = _stable_problem()
    real = prob.problem

    class FirstAttemptFails:
        def solve(self, **kwargs):
            if set(kwargs) == {"solver"}:  # the default Clarabel attempt passes no options
                raise cp.error.SolverError("Solver 'CLARABEL' failed. Try another solver")
            return real.solve(**kwargs)

        @property
        def status(self):
            return real.status

    monkeypatch.setattr(prob, "problem", FirstAttemptFails())
    search = search_decay_rate(prob, 2.0)
    assert search.verified
    assert search.best.solver.startswith("Clarabel (tight")
    assert any(s.solver_status == "solver_error" and s.solver == "Clarabel" for s in search.tried)


def test_every_attempt_failing_is_not_a_certificate(monkeypatch):
    prob = _stable_problem()
    monkeypatch.setattr(prob, "problem", _Tampered(prob, lambda lmi: None, error=True))
    search = search_decay_rate(prob, 2.0)
    assert not search.verified
    msg = search.failure_message()
    assert "Clarabel failed" in msg and "SCS" in msg


def test_the_transient_metric_has_a_smaller_constant_and_is_verified():
    """LMIProblem.transient (issue 10): the same dissipation LMI, solved for a small
    lambda_max(P) under P >= C'C, gives a verified solution whose envelope constant
    c = sqrt(||C P^-1 C'|| lambda_max P) is well below the bound-optimal one's, at the
    price of larger input gains."""
    from pathlib import Path

    from spikecert.certify.conditions import channels
    from spikecert.certify.lmi import LMIProblem
    from spikecert.certify.routes import _bound_inputs
    from spikecert.spec import load_spec

    study = load_spec(Path(__file__).resolve().parents[2] / "examples" / "single_link_manipulator.toml")
    low = study.loops[0].lower()
    blk = low.linear_blocks()
    problem = LMIProblem(blk["A"], channels(low), _bound_inputs(low), blk["C_xp"])
    bound = problem.solve(0.3)
    transient = problem.transient(0.3, 1e-6 * bound.p_max / bound.mu[0])
    assert bound.verified and transient.verified
    c_bound = np.sqrt(bound.output_gain * bound.p_max)
    c_transient = np.sqrt(transient.output_gain * transient.p_max)
    assert c_transient < 0.5 * c_bound
    assert transient.mu[0] > bound.mu[0]
    # Re-verified in float64 like any solution: the LMI matrix is negative definite.
    M = problem.matrix(problem.scale[:, None] * transient.P * problem.scale[None, :], transient.tau, transient.mu, 0.3)
    assert np.linalg.eigvalsh(M)[-1] < 0


def test_solver_names_are_cvxpy_constants():
    """The attempts name their solvers without importing cvxpy (an LTI certify never
    loads it): the spelled names must stay cvxpy's own."""
    from spikecert.certify import lmi

    assert (lmi.CLARABEL, lmi.SCS) == (cp.CLARABEL, cp.SCS)
    assert [a.solver for a in lmi.SOLVER_ATTEMPTS] == [cp.CLARABEL, cp.CLARABEL, cp.SCS]
