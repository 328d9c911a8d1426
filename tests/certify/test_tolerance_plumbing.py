"""Tolerances (issue 9): every one is printed in the certificate, every one reaches the
computation it governs, and no magic number is left outside ``spikecert/tolerances.py``."""

from __future__ import annotations

import io
import json
import re
import tokenize
from collections.abc import Callable
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import cvxpy as cp
import numpy as np
import pytest

from spikecert.certify import certify, kernels, lmi, nonlinear, routes
from spikecert.certify.checks import check_equilibrium, invariant_zeros
from spikecert.certify.lmi import LMIProblem, search_decay_rate, search_description, solver_attempts
from spikecert.certify.nonlinear import verify_lipschitz
from spikecert.certify.signals import analyse_signal
from spikecert.design import place
from spikecert.errors import DesignError, NumericalError
from spikecert.expr import parse_expr
from spikecert.linalg import pbh_modes
from spikecert.model import ClosedLoop, Decoder, Encoder, LTIController, Nonlinearity, Plant, Signal
from spikecert.tolerances import DEFAULT_TOLERANCES, Tolerances

ROOT = Path(__file__).resolve().parents[2]
FIELDS = [f.name for f in fields(Tolerances)]


def _pendulum() -> ClosedLoop:
    """A damped pendulum with a sector nonlinearity 0.2 sin z: the ISS LMI route runs."""
    nl = Nonlinearity(offset=np.zeros(2), G=np.array([[0.0], [1.0]]), H=np.array([[1.0, 0.0]]),
                      phi=(parse_expr("0.2*sin(z)", names={"z"}),), lipschitz=np.array([0.2]))
    plant = Plant(A=np.array([[0.0, 1.0], [-1.0, -1.0]]), B=np.array([[0.0], [1.0]]), C=np.eye(2),
                  nonlinearity=nl)
    ctrl = LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 2)), C=np.zeros((1, 0)), D=np.array([[-1.0, -1.0]]))
    return ClosedLoop(plant=plant, encoder=Encoder(thresholds=np.full((2, 2), 0.01)),
                      decoder=Decoder(A=-10 * np.eye(2), B=10 * np.eye(2), C=np.eye(2)), controller=ctrl,
                      noise=Signal.zero(2), disturbance=Signal.zero(plant.n_d), name="pendulum")


@pytest.fixture(scope="module")
def default_certificate():
    return certify(_pendulum())


# --------------------------------------------------------------------------- (a) printed in the certificate


def test_every_field_is_printed_in_the_certificate(default_certificate):
    printed = default_certificate.tolerances
    assert list(printed) == FIELDS
    for name in FIELDS:
        assert printed[name] == getattr(DEFAULT_TOLERANCES, name), name
    as_json = json.loads(json.dumps(default_certificate.to_dict()))["tolerances"]
    assert set(as_json) == set(FIELDS)
    assert as_json["envelope_fractions"] == list(DEFAULT_TOLERANCES.envelope_fractions)


def test_the_certificate_prints_the_tolerances_it_was_computed_with():
    tol = Tolerances(lmi_search_grid=4, lmi_search_refine=2, quad_rel=1e-7)
    cert = certify(_pendulum(), tol=tol)
    assert cert.tolerances == tol.as_dict()
    iss = cert.check("iss_lmi")
    assert iss.status == "pass"
    assert iss.data["solves"] == 4 + 2 + 2  # grid, the bracket's two points, the golden-section steps


def test_every_field_is_documented():
    doc = Tolerances.__doc__ or ""
    missing = [name for name in FIELDS if not re.search(rf"\b{name}\b", doc)]
    assert not missing, f"Tolerances fields without a docstring entry: {missing}"


def test_search_description_is_generated_from_the_settings():
    default = search_description(DEFAULT_TOLERANCES)
    # what the certificate has always said, now derived from the settings
    assert default["decay_rate_search"] == "log grid (8) + golden section (5)"
    assert default["sdp"] == lmi.SOLVER_DESCRIPTION == (
        "cvxpy: Clarabel, then Clarabel (tight tolerances, max_iter 400), then SCS (eps 1e-9) (each point re-verified)")
    assert default["lmi_margin"] == DEFAULT_TOLERANCES.lmi_margin
    assert "tol_gap_abs=1e-10" in default["solver_options"] and "max_iters=50000" in default["solver_options"]
    assert all(isinstance(v, (str, int, float)) for v in default.values())  # printable as a table
    tol = Tolerances(lmi_search_grid=5, lmi_search_refine=3, lmi_scs_eps=1e-7, lmi_tight_max_iter=900)
    changed = search_description(tol)
    assert changed["decay_rate_search"] == "log grid (5) + golden section (3)"
    assert "SCS (eps 1e-7)" in changed["sdp"] and "max_iter 900" in changed["sdp"]
    assert [a.options for a in solver_attempts(tol)][2] == dict(eps_abs=1e-7, eps_rel=1e-7, max_iters=50_000)


def test_a_search_describes_the_settings_it_ran_with():
    tol = Tolerances(lmi_search_grid=3, lmi_search_refine=1)
    search = search_decay_rate(LMIProblem(-np.eye(1), [], [np.eye(1)], np.eye(1), tol=tol), 2.0)
    assert search.description == search_description(tol)
    assert search.description["decay_rate_search"] == "log grid (3) + golden section (1)"


# --------------------------------------------------------------------------- (b) each reaches its computation


def test_a_coarser_quadrature_tolerance_changes_the_l1_bound():
    """K(s) = 30 (e^{-s} - e^{-2s}) >= 0 integrates to 15.  The integral stops once its
    tail bound ||C|| kappa |X_N| / sigma (loose: kappa ~ 35 for this non-normal A) is
    below quad_rel * quad_tail of the integral, and adds it: coarser, larger, still >= 15."""
    A, B, C = np.array([[-1.0, 30.0], [0.0, -2.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    fine_pos, fine_neg = kernels.l1_parts(A, B, C)
    coarse_pos, coarse_neg = kernels.l1_parts(A, B, C, tol=Tolerances(quad_rel=1e-2))
    assert 15.0 <= fine_pos[0, 0] < coarse_pos[0, 0] <= 15.0 * (1 + 1e-5)
    assert 0.0 <= fine_neg[0, 0] < coarse_neg[0, 0] <= 1e-5  # K >= 0: only the added tail
    assert kernels.l1_parts(A, B, C, tol=Tolerances(quad_tail=10.0))[0][0, 0] > fine_pos[0, 0]
    fine_s = kernels.l1_spectral(A, B, C)
    coarse_s = kernels.l1_spectral(A, B, C, tol=Tolerances(quad_rel=1e-2))
    assert 15.0 <= fine_s < coarse_s <= 15.0 * (1 + 1e-3)


def test_a_smaller_search_grid_means_fewer_lmi_solves(monkeypatch: pytest.MonkeyPatch) -> None:
    solves: list[float] = []
    real = LMIProblem.solve

    def counting(self, lam, *args, **kwargs):
        solves.append(lam)
        return real(self, lam, *args, **kwargs)

    monkeypatch.setattr(LMIProblem, "solve", counting)

    def run(tol: Tolerances) -> int:
        solves.clear()
        search = search_decay_rate(LMIProblem(-np.eye(2), [], [np.eye(2)], np.eye(2), tol=tol), 2.0)
        assert search.verified and len(search.tried) == len(solves)
        return len(solves)

    assert run(DEFAULT_TOLERANCES) == 8 + 2 + 5
    assert run(Tolerances(lmi_search_grid=4)) == 4 + 2 + 5
    assert run(Tolerances(lmi_search_refine=0)) == 8 + 2
    # the grid's span is a setting too
    solves.clear()
    search_decay_rate(LMIProblem(-np.eye(2), [], [np.eye(2)], np.eye(2),
                                 tol=Tolerances(lmi_search_lo=0.5, lmi_search_refine=0)), 2.0)
    assert min(solves[:8]) == pytest.approx(1.0)


def test_solver_settings_reach_the_solver(monkeypatch):
    """The first attempt fails on every point: the second runs with the tolerances' settings."""
    tol = Tolerances(lmi_tight_max_iter=123, lmi_tight_tol=1e-8, lmi_tight_static_reg=1e-6)
    prob = LMIProblem(-np.eye(1), [], [np.eye(1)], np.eye(1), tol=tol)
    real, seen = prob.problem, []

    class Recorder:
        def solve(self, **kwargs):
            seen.append(kwargs)
            if set(kwargs) == {"solver"}:  # the default Clarabel attempt passes no options
                raise cp.error.SolverError("simulated failure")
            return real.solve(**kwargs)

        @property
        def status(self):
            return real.status

    monkeypatch.setattr(prob, "problem", Recorder())
    search = search_decay_rate(prob, 2.0)
    assert search.verified and search.best.solver == "Clarabel (tight tolerances, max_iter 123)"
    assert seen[-1] == dict(solver=cp.CLARABEL, max_iter=123, tol_gap_abs=1e-8, tol_gap_rel=1e-8, tol_feas=1e-8,
                            static_regularization_constant=1e-6)


def _lipschitz_work(depth: int, monkeypatch) -> tuple[str, int]:
    """z exp(-z^2) has sup |phi'| = 1 on [-3, 3], but one interval enclosure of its
    derivative is far wider: the proof must bisect."""
    calls: list[tuple[float, float]] = []
    real = nonlinear.interval_sup_abs

    def counting(expr, env):
        calls.append(env["z"])
        return real(expr, env)

    monkeypatch.setattr(nonlinear, "interval_sup_abs", counting)
    nl = Nonlinearity(offset=np.zeros(1), G=np.ones((1, 1)), H=np.ones((1, 1)),
                      phi=(parse_expr("z*exp(-z*z)", names={"z"}),), lipschitz=np.array([1.0]),
                      region=((-3.0, 3.0),))
    (v,) = verify_lipschitz(nl, tol=Tolerances(lipschitz_depth=depth))
    return v.status, len(calls)


def test_the_lipschitz_subdivision_budget_changes_the_proof(monkeypatch):
    full = _lipschitz_work(DEFAULT_TOLERANCES.lipschitz_depth, monkeypatch)
    short = _lipschitz_work(4, monkeypatch)
    none = _lipschitz_work(0, monkeypatch)
    assert full[0] == "proven_on_region"
    assert short[0] == none[0] == "unproven"
    assert full[1] > short[1] > none[1] == 2  # the whole line, then the region once


def test_lipschitz_samples_are_a_setting():
    """0.96 sin(z) against a declared 0.92: the samples refute it; with two samples
    (z = -100, 100, where |phi'| = 0.96 |cos 100| < 0.92) they cannot."""
    nl = Nonlinearity(offset=np.zeros(1), G=np.ones((1, 1)), H=np.ones((1, 1)),
                      phi=(parse_expr("0.96*sin(z)", names={"z"}),), lipschitz=np.array([0.92]))
    assert verify_lipschitz(nl)[0].status == "refuted"
    assert verify_lipschitz(nl, tol=Tolerances(lipschitz_samples=2))[0].status == "unproven"


def test_signal_refutation_samples_are_a_setting():
    expr = parse_expr("sin(t) + 0.5*sin(sqrt(2)*t)", names={"t"})
    signal = Signal(expressions=(expr,), bounds=(1.2,))
    note = analyse_signal(signal, "noise")[0].note
    assert "refuted" in note
    assert "refuted" not in analyse_signal(signal, "noise", tol=Tolerances(signal_refute_samples=1))[0].note


def _offset_check(tol: Tolerances):
    """The equilibrium check of x' = -x + u, u = -y_hat + u0 with u0 off by 1e-12."""
    loop = ClosedLoop(plant=Plant(A=[[-1.0]], B=[[1.0]], C=[[1.0]], y0=[2.0]),
                      encoder=Encoder(thresholds=[[0.01, 0.01]]),
                      decoder=Decoder(A=[[-10.0]], B=[[10.0]], C=[[1.0]]),
                      controller=LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)), D=[[-1.0]],
                                               u0=[2.0 + 1e-12]),
                      noise=Signal.zero(1), disturbance=Signal.zero(0), name="offset")
    return check_equilibrium(loop.lower(), tol)


def _non_normal() -> np.ndarray:
    return np.array([[-1.0, 30.0], [0.0, -2.0]])


CHANGES: list[tuple[dict[str, Any], Callable[[Tolerances], object]]] = [
    # rounding allowances: the constant moves with the allowance
    (dict(inflate_eig=1e-3),
     lambda tol: LMIProblem(-np.diag([1.0, 3.0]), [], [np.eye(2)], np.eye(2), tol=tol).solve(1.0).p_max),
    (dict(inflate_closed_form=1e-3), lambda tol: kernels.exp_bound(-np.eye(2), tol=tol).kappa),
    (dict(inflate_accumulated=1e-3),
     lambda tol: kernels.semigroup_bounds(np.array([[-1.0, 1e4], [0.0, -2.0]]), tol=tol)[0][0]),
    # the LMI objective and its solver attempts
    (dict(lmi_regularisation=1e-1),
     lambda tol: LMIProblem(-np.diag([1.0, 3.0]), [], [np.eye(2)], np.eye(2), tol=tol).solve(1.0).p_max),
    (dict(lmi_margin=1e-2), lambda tol: LMIProblem(-np.eye(2), [], [np.eye(2)], np.eye(2), tol=tol).solve(1.0).max_eig),
    # exponential bounds
    (dict(lyapunov_fractions=(0.25,)), lambda tol: kernels.exp_bound(_non_normal(), tol=tol).sigma),
    (dict(normal_rel=1.0), lambda tol: kernels.exp_bound(np.array([[-1.0, 0.1], [0.0, -1.0]]), tol=tol).kappa),
    (dict(semigroup_horizon=10.0), lambda tol: len(kernels.semigroup_bounds(_non_normal(), tol=tol))),
    (dict(semigroup_candidates=4), lambda tol: len(kernels.semigroup_bounds(_non_normal(), tol=tol))),
    # a stiff Jordan block: the sub-steps of a capped grid step and the local growth grid
    (dict(semigroup_fine_points=20_000),
     lambda tol: kernels.semigroup_bounds(np.array([[-1.0, 1e4], [0.0, -1.0]]), tol=tol)[0][0]),
    (dict(semigroup_local_points=8),
     lambda tol: kernels.local_growth(np.array([[-1.0, 1e4], [0.0, -1.0]]), 1e-2, tol=tol)),
    # L1 integrals: the sign-exact step, the tail bound, negligible intervals, the trapezoid step
    (dict(exact_step=0.2), lambda tol: kernels.l1_parts(_non_normal(), np.eye(2), np.eye(2), tol=tol)[0].sum()),
    (dict(lyapunov_fractions=(0.25,)),  # the tail bound uses exp_bound with the same tolerances
     lambda tol: kernels.l1_parts(_non_normal(), np.eye(2), np.eye(2), tol=tol)[1].sum()),
    (dict(exact_negligible_rel=1e-3),
     lambda tol: kernels.l1_parts(_non_normal(), np.eye(2), np.eye(2), tol=tol)[1].sum()),
    (dict(quad_step=1e-2), lambda tol: kernels.l1_spectral(_non_normal(), np.eye(2), np.eye(2), tol=tol)),
    # the equilibrium offset (issue 24, defect 11): where a residual stops being rounding,
    # where it stops being accepted, and the LMI rate it costs
    (dict(equilibrium_rounding=1e6), lambda tol: str(_offset_check(tol).data["disturbance"])),
    (dict(equilibrium_offset_rel=1e-14), lambda tol: _offset_check(tol).status),
    (dict(equilibrium_offset_rate=1e-3),
     lambda tol: routes._offset_solution(lmi.LMISolution(lam=1.0, verified=True, solver_status="optimal", message="",
                                                         mu=np.ones(1), p_max=2.0), 1.0, np.zeros(1), tol).lam),
    # structural checks and design
    (dict(zero_finite_max=1.0),
     lambda tol: invariant_zeros(-np.diag([1.0, 2.0]), np.ones((2, 1)), np.ones((1, 2)), tol=tol).size),  # -1.5
    (dict(eig_same_rel=1.0), lambda tol: len(pbh_modes(-np.diag([1.0, 1.5]), np.eye(2), only_unstable=False,
                                                       tol=tol))),
]


@pytest.mark.parametrize("changed, compute", CHANGES, ids=[",".join(c) for c, _ in CHANGES])
def test_a_changed_tolerance_changes_what_it_governs(changed, compute):
    before = compute(DEFAULT_TOLERANCES)
    after = compute(replace(DEFAULT_TOLERANCES, **changed))
    assert before != after, f"{changed} did not reach its computation"


def test_the_gain_limit_of_a_placement_is_a_setting():
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    place(A, B, [-1.0, -2.0], what="t")
    with pytest.raises(DesignError, match="nearly uncontrollable"):
        place(A, B, [-1.0, -2.0], what="t", tol=Tolerances(gain_ratio_max=0.1))


def test_kernel_budgets_are_settings():
    """Decay rates 0.1 (a lightly damped pair and a real mode, no spectral gap) against
    ||A|| ~ 10: integrated with the default budgets, refused when it counts as stiff and
    its grid may not exceed 1000 steps."""
    A = np.zeros((3, 3))
    A[:2, :2] = [[-0.1, 10.0], [-10.0, -0.1]]
    A[2, 2] = -0.1
    pos, neg = kernels.l1_parts(A, np.ones((3, 1)), np.ones((1, 3)))
    assert np.all(np.isfinite(pos)) and np.all(np.isfinite(neg))
    with pytest.raises(NumericalError, match="too slow"):
        kernels.l1_parts(A, np.ones((3, 1)), np.ones((1, 3)), tol=Tolerances(kernel_stiff_ratio=10.0,
                                                                              kernel_max_steps=1000))


# --------------------------------------------------------------------------- (c) no magic numbers left

OWNED = [
    "spikecert/certify/kernels.py", "spikecert/certify/lmi.py", "spikecert/certify/signals.py",
    "spikecert/certify/nonlinear.py", "spikecert/certify/checks.py", "spikecert/certify/bounds.py",
    "spikecert/linalg.py", "spikecert/design.py", "spikecert/_matrix.py",
]
#: Literals that are arithmetic, not tolerances: (file, literal) -> why.
ALLOWED = {
    ("spikecert/certify/kernels.py", "1e-300"): "_TINY, a positive floor of a stopping test's scale (0 <= 0)",
}
_POWER = re.compile(r"^[0-9][0-9_]*(?:\.[0-9_]*)?[eE]([+-]?[0-9]+)$")


def _power_literals(path: Path) -> list[tuple[int, str]]:
    """Number tokens of the form m e+-N with |N| >= 6 (comments and strings are not tokens)."""
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if tok.type == tokenize.NUMBER:
            m = _POWER.match(tok.string)
            if m and abs(int(m.group(1))) >= 6:
                out.append((tok.start[0], tok.string))
    return out


def test_the_literal_scanner_sees_literals_and_not_prose(tmp_path):
    sample = tmp_path / "x.py"
    sample.write_text('"""1e-9 in prose"""\nx = 1e-9  # 1e-12 in a comment\ny = 2.5E+7\nz = 1e-5\n')
    assert _power_literals(sample) == [(2, "1e-9"), (3, "2.5E+7")]


@pytest.mark.parametrize("name", OWNED)
def test_no_magic_powers_of_ten_outside_tolerances(name):
    found = [(line, lit) for line, lit in _power_literals(ROOT / name) if (name, lit) not in ALLOWED]
    assert not found, f"{name}: literals {found} belong in spikecert/tolerances.py (or in ALLOWED with a reason)"


def test_the_allow_list_is_still_needed():
    for name, lit in ALLOWED:
        assert lit in [x for _, x in _power_literals(ROOT / name)], (name, lit)
