"""ISS Lyapunov LMIs (THEORY section 4), solved with cvxpy + Clarabel and re-verified.

For x' = A x + sum_j G_j phi_j + sum_g B_g v_g with |phi_j| <= L_j |H_j x|, the
quadratic V = x'Px satisfies V' <= -lambda V + sum_g mu_g |v_g|^2 whenever

    M = [ A'P + PA + lambda P + sum_j tau_j L_j^2 H_j'H_j   P G   P B ]
        [ G'P                                              -T     0   ]  <= 0,
        [ B'P                                               0    -U   ]

T = diag(tau), U = blockdiag(mu_g I) (S-procedure).  The inputs are pre-scaled by
their sup-norm bounds: the objective sum_g w_g mu_g with w_g = S_g^2 (a
parameter) minimises the bound limsup V <= sum_g mu_g S_g^2 / lambda.

Conditioning: the state is scaled by the diagonal (power-of-two, hence exact)
balancing of A before solving.  Re-verification: the LMI matrix is formed again in
float64 at the returned point and its largest eigenvalue must be below minus a
rounding slack; P must be positive definite.  Negative definiteness is invariant
under the exact diagonal congruence, so verifying the scaled matrix proves the
original.  A solve whose status is not ``optimal`` is never a pass.

Every setting (margins, the regularisation weight, the decay-rate grid, the solver
attempts) comes from the problem's :class:`~spikecert.tolerances.Tolerances`;
:func:`search_description` describes them for the certificate.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.linalg import matrix_balance

from ..tolerances import DEFAULT_TOLERANCES, Tolerances

if TYPE_CHECKING:  # pragma: no cover
    import cvxpy as cp

__all__ = ["LMIProblem", "LMISolution", "LMISearch", "SolverAttempt", "search_decay_rate", "search_description",
           "solver_attempts", "SOLVER_ATTEMPTS", "SOLVER_DESCRIPTION"]

EPS = np.finfo(float).eps
#: Golden-section ratio (sqrt 5 - 1) / 2 of the decay-rate refinement (a constant, not a setting).
GOLDEN = (np.sqrt(5) - 1) / 2
#: Multiples of n eps in the rounding slacks of the re-verification (rounding-error analysis).
ROUNDING_ULPS = 8
#: cvxpy's names of the solvers (its constants cp.CLARABEL and cp.SCS, pinned by a test):
#: spelled here so that describing the attempts does not import cvxpy.  cvxpy is imported
#: where a problem is built or solved: an LTI loop solves no LMI and does not load it
#: (about 0.6 s of certify's start-up).
CLARABEL = "CLARABEL"
SCS = "SCS"


class SolverAttempt(NamedTuple):
    """One way of solving the SDP: a display name, the cvxpy solver and its options."""

    name: str
    solver: str
    options: dict[str, float | int]


def _sci(x: float) -> str:
    """A setting for a name: 1e-10, 5e-7, 0.25 (shortest exact-looking form)."""
    if x != 0 and not 1e-3 <= abs(x) < 1e4:
        mant, exp = f"{x:.12e}".split("e")
        return f"{mant.rstrip('0').rstrip('.')}e{int(exp)}"
    return f"{x:g}"


def solver_attempts(tol: Tolerances = DEFAULT_TOLERANCES) -> tuple[SolverAttempt, ...]:
    """The solver attempts, in order, built from ``tol`` (cvxpy's advice on a failed
    solve: other settings, another solver).  A decay-rate search moves to the next
    attempt only when none of its points verified.  Clarabel with its defaults;
    Clarabel with tighter tolerances (tol.lmi_tight_tol), more iterations
    (tol.lmi_tight_max_iter) and stronger static regularisation
    (tol.lmi_tight_static_reg); SCS (first order, eps tol.lmi_scs_eps, up to
    tol.lmi_scs_max_iters iterations; re-verified like the others, so a loose point is
    refused, never accepted)."""
    tight = tol.lmi_tight_tol
    return (
        SolverAttempt("Clarabel", CLARABEL, {}),
        SolverAttempt(f"Clarabel (tight tolerances, max_iter {tol.lmi_tight_max_iter})", CLARABEL,
                      dict(max_iter=tol.lmi_tight_max_iter, tol_gap_abs=tight, tol_gap_rel=tight, tol_feas=tight,
                           static_regularization_constant=tol.lmi_tight_static_reg)),
        SolverAttempt(f"SCS (eps {_sci(tol.lmi_scs_eps)})", SCS,
                      dict(eps_abs=tol.lmi_scs_eps, eps_rel=tol.lmi_scs_eps, max_iters=tol.lmi_scs_max_iters)),
    )


def _sdp_description(attempts: tuple[SolverAttempt, ...]) -> str:
    return "cvxpy: " + ", then ".join(a.name for a in attempts) + " (each point re-verified)"


#: The attempts and their one-line description with the default tolerances.
SOLVER_ATTEMPTS: tuple[SolverAttempt, ...] = solver_attempts(DEFAULT_TOLERANCES)
SOLVER_DESCRIPTION = _sdp_description(SOLVER_ATTEMPTS)


def search_description(tol: Tolerances = DEFAULT_TOLERANCES, *, n_grid: int | None = None,
                       n_refine: int | None = None) -> dict[str, str | float | int]:
    """What the certificate says about the SDP and the decay-rate search run with ``tol``.

    Generated from the settings actually used: the solver attempts and their options,
    the margins, the regularisation weight, the grid (size and span) and the number of
    golden-section steps (``n_grid`` / ``n_refine`` when a search overrides them).
    Flat (strings and numbers) so that every report can print it as a table.
    """
    attempts = solver_attempts(tol)
    n_grid = tol.lmi_search_grid if n_grid is None else n_grid
    n_refine = tol.lmi_search_refine if n_refine is None else n_refine
    options = "; ".join(
        f"{a.name}: " + (", ".join(f"{k}={_sci(v) if isinstance(v, float) else v}" for k, v in a.options.items())
                         or "solver defaults") for a in attempts)
    return dict(
        sdp=_sdp_description(attempts),
        solver_options=options,
        lmi_margin=tol.lmi_margin,
        lmi_verify=tol.lmi_verify,
        regularisation=tol.lmi_regularisation,
        decay_rate_search=f"log grid ({n_grid}) + golden section ({n_refine})",
        decay_rate_grid=(f"{n_grid} log-spaced points over [{_sci(tol.lmi_search_lo)}, {_sci(tol.lmi_search_hi)}]"
                         f" x lambda_max, then {n_refine} golden-section steps around the best verified point"
                         f"; the next solver attempt only when no point verified"),
    )


@dataclass(frozen=True)
class LMISolution:
    """One solve at a fixed decay rate ``lam`` (only meaningful if ``verified``)."""

    lam: float
    verified: bool
    solver_status: str
    message: str
    P: np.ndarray | None = None
    tau: np.ndarray | None = None
    mu: np.ndarray | None = None  # per input group, for the scaled inputs
    max_eig: float | None = None  # largest eigenvalue of the LMI matrix (scaled coordinates)
    slack: float | None = None  # rounding slack it had to beat
    output_gain: float | None = None  # ||C P^-1 C'|| (|Cx|^2 <= output_gain * V)
    p_max: float | None = None  # lambda_max(P)
    solver: str = ""  # which solver attempt (:func:`solver_attempts`) produced it

    def bound_sq(self, weights) -> float:
        """output_gain * sum_g mu_g S_g^2 / lam with ``weights`` = S_g^2: the squared
        bound on |C x| once V has settled (THEORY section 4)."""
        if not self.verified or self.mu is None or self.output_gain is None:
            return np.inf
        return float(self.output_gain * np.dot(self.mu, weights) / self.lam) if self.mu.size else 0.0


class LMIProblem:
    """The parametrised SDP for one system; solve it at many decay rates.

    Parameters
    ----------
    A
        n x n state matrix (Hurwitz linear part).
    channels
        Sector terms: list of ``(G_j, H_j, L_j)`` with G_j an n-vector, H_j an n-vector.
    inputs
        Input groups: list of nonempty n x k_g matrices.
    C
        Output matrix of the bounded quantity (normalisation P >= C'C).
    tol
        Margins, regularisation, solver attempts and the decay-rate search of
        :func:`search_decay_rate` (all from this one object).
    """

    def __init__(self, A, channels, inputs, C, *, tol: Tolerances = DEFAULT_TOLERANCES) -> None:
        A = np.asarray(A, dtype=float)
        n = A.shape[0]
        # A channel with L = 0 is identically zero; keeping it would leave tau unbounded.
        channels = [c for c in channels if float(c[2]) > 0]
        self.n = n
        self.tol = tol
        self.attempts = solver_attempts(tol)
        # Exact diagonal scaling x = D x~ (powers of two).
        _, (scale, _perm) = matrix_balance(A, permute=False, separate=True)
        self.scale = scale
        d, dinv = scale, 1.0 / scale
        self.A = A
        self.As = dinv[:, None] * A * d[None, :]
        self.Gs = [dinv * np.asarray(g, float) for g, _, _ in channels]
        self.Hs = [np.asarray(h, float) * d for _, h, _ in channels]
        self.Ls = np.array([float(l) for _, _, l in channels])
        self.Bs = [dinv[:, None] * np.asarray(b, float) for b in inputs]
        self.C = np.asarray(C, dtype=float)
        self.Cs = self.C * d[None, :]
        self._transient: tuple[cp.Problem, cp.Parameter] | None = None  # built by transient() when first used
        self._build()

    def _build(self) -> None:
        import cvxpy as cp

        n, m, k = self.n, len(self.Gs), len(self.Bs)
        self.lam = cp.Parameter(nonneg=True)
        self.weights = cp.Parameter(k, nonneg=True) if k else None
        self.Pv = cp.Variable((n, n), symmetric=True)
        self.tauv = cp.Variable(m, nonneg=True) if m else None
        self.muv = cp.Variable(k, nonneg=True) if k else None
        tau = [self.tauv[j] for j in range(m)] if self.tauv is not None else []
        mu = [self.muv[g] for g in range(k)] if self.muv is not None else []
        P, A = self.Pv, self.As
        top = A.T @ P + P @ A + self.lam * P
        for j in range(m):
            hh = np.outer(self.Hs[j], self.Hs[j]) * self.Ls[j] ** 2
            top = top + tau[j] * hh
        cols = []
        for j in range(m):
            cols.append(P @ self.Gs[j].reshape(-1, 1))
        for g in range(k):
            cols.append(P @ self.Bs[g])
        widths = [1] * m + [b.shape[1] for b in self.Bs]
        blocks = [[top] + cols]
        for a, wa in enumerate(widths):
            row = [cols[a].T]
            for b, wb in enumerate(widths):
                if a != b:
                    row.append(np.zeros((wa, wb)))
                elif a < m:
                    row.append(-tau[a] * np.eye(1))
                else:
                    row.append(-mu[a - m] * np.eye(wa))
            blocks.append(row)
        M = cp.bmat(blocks)
        self.dim = M.shape[0]
        Ms = (M + M.T) / 2
        self.tv = cp.Variable(nonneg=True)
        self._dissipation = Ms << -self.tol.lmi_margin * np.eye(self.dim)
        cons = [self._dissipation,
                P >> self.Cs.T @ self.Cs + self.tol.lmi_margin * np.eye(n),
                P << self.tv * np.eye(n)]
        # A small weight on lambda_max(P) keeps the optimal set bounded (directions of P
        # the objective does not see would otherwise make the solve inaccurate) and
        # tightens the envelope constant c = sqrt(||C P^-1 C'|| lambda_max(P)).
        fit = self.weights @ self.muv if self.weights is not None and self.muv is not None else 0
        objective = fit + self.tol.lmi_regularisation * self.tv
        self.problem = cp.Problem(cp.Minimize(objective), cons)

    def matrix(self, P, tau, mu, lam) -> np.ndarray:
        """The LMI matrix in scaled coordinates at a given point (float64)."""
        n, m = self.n, len(self.Gs)
        top = self.As.T @ P + P @ self.As + lam * P
        for j in range(m):
            top += tau[j] * self.Ls[j] ** 2 * np.outer(self.Hs[j], self.Hs[j])
        cols = [P @ g.reshape(-1, 1) for g in self.Gs] + [P @ b for b in self.Bs]
        diag = [np.array([[-tau[j]]]) for j in range(m)] + [-mu[g] * np.eye(b.shape[1]) for g, b in enumerate(self.Bs)]
        size = n + sum(c.shape[1] for c in cols)
        M = np.zeros((size, size))
        M[:n, :n] = top
        at = n
        for c, dg in zip(cols, diag):
            w = c.shape[1]
            M[:n, at:at + w] = c
            M[at:at + w, :n] = c.T
            M[at:at + w, at:at + w] = dg
            at += w
        return (M + M.T) / 2

    def solve(self, lam: float, weights=None, *, attempt: int = 0) -> LMISolution:
        """Solve at decay rate ``lam`` with solver attempt ``attempt`` of
        ``self.attempts`` (:func:`solver_attempts` of the problem's tolerances) and
        re-verify the returned point.

        ``weights`` (one per kept input group, >= 0) weight the objective; they are
        normalised to max 1 for conditioning (the minimiser does not change).  Every
        point is re-verified the same way, whichever solver produced it.
        """
        self.lam.value = float(lam)
        if self.weights is not None:
            w = np.ones(len(self.Bs)) if weights is None else np.asarray(weights, float)
            self.weights.value = w / w.max() if w.max() > 0 else np.ones_like(w)
        return self._attempt(lam, self.attempts[attempt])

    def invariance(self, lam: float, s_sq, x0s, rows, rooms, *, attempt: int = 0) -> LMISolution:
        """A solution of the same dissipation LMI chosen for region invariance.

        With Q = P / c (the LMI is homogeneous in (P, tau, mu)), the level set
        {X'QX <= 1} holds every initial state and the ultimate set, and lies in every
        region, when X0'Q X0 <= s, sum_g mu_g S_g^2 / lambda <= s (s < 1) and
        l Q^-1 l' <= room^2, i.e. [[Q, l'], [l, room^2]] >= 0 (Schur complement), for
        each argument l X of a phi_j with room the distance from its value at the
        target to the nearer end of the region.  s is minimised.  The returned point
        is re-verified like any other; callers re-check the containment in float64.
        """
        import cvxpy as cp

        d = self.scale
        n = self.n
        Q = self.Pv
        sv = cp.Variable()
        cons = [self._dissipation, Q >> self.tol.lmi_margin * np.eye(n)]
        for x0 in np.atleast_2d(np.asarray(x0s, float)) if x0s is not None else []:
            xs = x0 / d
            cons.append(xs @ Q @ xs <= sv)
        if self.muv is not None:
            cons.append(self.muv @ (np.asarray(s_sq, float) / lam) <= sv)
        for row, room in zip(rows, rooms):
            ls = (np.asarray(row, float) * d).reshape(1, -1)
            cons.append(cp.bmat([[Q, ls.T], [ls, np.array([[room ** 2]])]]) >> 0)
        problem = cp.Problem(cp.Minimize(sv), cons)
        self.lam.value = float(lam)
        return self._attempt(lam, self.attempts[attempt], problem=problem)

    def row_gains(self, sol: LMISolution, rows: np.ndarray) -> np.ndarray:
        """r P^-1 r' for each row r of ``rows`` (|r x|^2 <= that * V), computed in the
        scaled coordinates of the solve and inflated by tol.inflate_eig, as output_gain."""
        assert sol.P is not None
        Ps = self.scale[:, None] * sol.P * self.scale[None, :]
        Rs = np.asarray(rows, float) * self.scale[None, :]
        quad = np.einsum("ij,ji->i", Rs, np.linalg.solve(Ps, Rs.T))
        return np.maximum(quad, 0.0) * (1 + self.tol.inflate_eig)

    def transient(self, lam: float, kappa: float, weights=None, *, attempt: int = 0) -> LMISolution:
        """A solution of the same dissipation LMI chosen for a small transient constant.

        The envelope of a solution is c exp(-lambda t / 2)|X0| + b with
        c^2 = ||C P^-1 C'|| lambda_max(P) <= lambda_max(P) (P >= C'C) and
        b^2 = ||C P^-1 C'|| sum_g mu_g S_g^2 / lambda: the search of
        :func:`search_decay_rate` minimises the second, this minimises
        lambda_max(P) + kappa sum_g w_g mu_g over the same constraints (lambda_max of P in
        the original coordinates, where |X0| is measured: P_s <= t D^2 in the scaled ones),
        so a small kappa trades a larger b for a smaller c.  ``weights`` are normalised as
        in :meth:`solve`.  The returned point is re-verified like any other (:meth:`solve`).
        """
        if self._transient is None:
            import cvxpy as cp

            t = cp.Variable(nonneg=True)
            kp = cp.Parameter(nonneg=True)
            fit = self.weights @ self.muv if self.weights is not None and self.muv is not None else 0
            cons = [self._dissipation, self.Pv >> self.Cs.T @ self.Cs + self.tol.lmi_margin * np.eye(self.n),
                    self.Pv << t * np.diag(self.scale ** 2)]
            self._transient = (cp.Problem(cp.Minimize(t + kp * fit), cons), kp)
        problem, kp = self._transient
        self.lam.value = float(lam)
        kp.value = float(kappa)
        if self.weights is not None:
            w = np.ones(len(self.Bs)) if weights is None else np.asarray(weights, float)
            self.weights.value = w / w.max() if w.max() > 0 else np.ones_like(w)
        return self._attempt(lam, self.attempts[attempt], problem=problem)

    def _attempt(self, lam: float, attempt: SolverAttempt, problem=None) -> LMISolution:
        import cvxpy as cp

        name = attempt.name
        problem = self.problem if problem is None else problem
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the status is inspected below
                problem.solve(solver=attempt.solver, **attempt.options)
        except (cp.error.SolverError, ArithmeticError, ValueError) as exc:
            return LMISolution(lam=lam, verified=False, solver_status="solver_error",
                               message=f"{name} failed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}",
                               solver=name)
        status = problem.status
        if status != cp.OPTIMAL or self.Pv.value is None:
            hint = ("the LMI is infeasible at this decay rate" if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
                    else "inaccurate solve: not accepted as a certificate")
            return LMISolution(lam=lam, verified=False, solver_status=str(status),
                               message=f"{name} returned {status}: {hint}", solver=name)
        Ps = (self.Pv.value + self.Pv.value.T) / 2
        tau_v = self.tauv.value if self.tauv is not None else np.zeros(0)
        mu_v = self.muv.value if self.muv is not None else np.zeros(0)
        tau = np.maximum(tau_v, 0.0) if tau_v is not None else np.full(len(self.Gs), np.nan)
        mu = np.maximum(mu_v, 0.0) if mu_v is not None else np.full(len(self.Bs), np.nan)
        if not (np.all(np.isfinite(Ps)) and np.all(np.isfinite(tau)) and np.all(np.isfinite(mu))):
            return LMISolution(lam=lam, verified=False, solver_status="non_finite",
                               message=f"{name} returned a non-finite point", solver=name)
        M = self.matrix(Ps, tau, mu, lam)
        max_eig = float(np.linalg.eigvalsh(M)[-1])
        nrm = float(np.linalg.norm(M, "fro")) + float(np.linalg.norm(self.As, "fro") * np.linalg.norm(Ps, "fro"))
        slack = max(ROUNDING_ULPS * M.shape[0] * EPS * nrm, self.tol.lmi_verify * float(np.linalg.norm(M, "fro")))
        p_eigs = np.linalg.eigvalsh(Ps)
        ok = max_eig <= -slack and p_eigs[0] > ROUNDING_ULPS * self.n * EPS * p_eigs[-1]
        # Back to original coordinates: P = D^-1 Ps D^-1.
        dinv = 1.0 / self.scale
        P = dinv[:, None] * Ps * dinv[None, :]
        Pinv_s = np.linalg.inv(Ps)
        inflate = 1 + self.tol.inflate_eig
        out_gain = float(np.linalg.eigvalsh(self.Cs @ Pinv_s @ self.Cs.T)[-1]) * inflate if self.C.size else 0.0
        p_max = float(np.linalg.eigvalsh(P)[-1]) * inflate
        msg = (f"verified ({name}): max eig of the LMI matrix {max_eig:.3e} <= -{slack:.1e}" if ok
               else f"re-verification failed ({name}): max eig of the LMI matrix {max_eig:.3e} > -{slack:.1e} "
                    "(or P not positive definite); the solver's point is not a certificate")
        return LMISolution(lam=lam, verified=bool(ok), solver_status=str(status), message=msg, P=P, tau=tau,
                           mu=mu, max_eig=max_eig, slack=slack, output_gain=out_gain, p_max=p_max, solver=name)


@dataclass(frozen=True)
class LMISearch:
    """The best verified solution over the decay-rate search, what was tried, and the
    settings it ran with (``description``: :func:`search_description` of the problem's
    tolerances and the grid actually used)."""

    best: LMISolution | None
    tried: tuple[LMISolution, ...] = field(default_factory=tuple)
    description: dict[str, str | float | int] = field(default_factory=dict)

    @property
    def verified(self) -> bool:
        return self.best is not None and self.best.verified

    def failure_message(self) -> str:
        if not self.tried:
            return "no decay rate could be tried (linear part not Hurwitz)"
        per_solver: dict[str, list[str]] = {}
        for s in self.tried:
            msgs = per_solver.setdefault(s.solver, [])
            if s.message not in msgs:
                msgs.append(s.message)
        return "; ".join("; ".join(sorted(m)[:2]) for m in per_solver.values())


def search_decay_rate(problem: LMIProblem, lam_max: float, *, weights=None, n_grid: int | None = None,
                      n_refine: int | None = None) -> LMISearch:
    """Minimise ``solution.bound_sq(weights)`` over lambda in (0, lam_max).

    A log-spaced grid of ``n_grid`` points over [tol.lmi_search_lo, tol.lmi_search_hi]
    * lam_max followed by ``n_refine`` golden-section steps around the best verified
    point (defaults tol.lmi_search_grid and tol.lmi_search_refine, tol =
    ``problem.tol``).  Only verified solutions count.  When no point of the search
    verifies, the whole search is run again with the next solver attempt of
    ``problem.attempts`` (other Clarabel settings, then SCS); what every attempt
    returned is kept in ``tried``, the settings in ``description``.
    """
    tol = problem.tol
    n_grid = tol.lmi_search_grid if n_grid is None else n_grid
    n_refine = tol.lmi_search_refine if n_refine is None else n_refine
    description = search_description(tol, n_grid=n_grid, n_refine=n_refine)
    tried: list[LMISolution] = []
    for attempt in range(len(problem.attempts)):
        search = _search_once(problem, lam_max, weights, n_grid, n_refine, attempt)
        tried.extend(search.tried)
        if search.verified or not search.tried:
            return LMISearch(best=search.best, tried=tuple(tried), description=description)
        if all(s.solver_status in ("infeasible",) for s in search.tried):
            break  # every decay rate reported infeasible: another solver will not change that
    return LMISearch(best=None, tried=tuple(tried), description=description)


def _scorer(problem: LMIProblem, w: np.ndarray) -> Callable[[LMISolution], float]:
    """What the search minimises: the squared bound, or with no input ||C P^-1 C'|| lambda_max(P)."""
    if len(problem.Bs):
        return lambda s: s.bound_sq(w)

    def envelope(s: LMISolution) -> float:
        if s.output_gain is None or s.p_max is None:
            return np.inf
        return s.output_gain * s.p_max

    return envelope


def _search_once(problem: LMIProblem, lam_max: float, weights, n_grid: int, n_refine: int,
                 attempt: int) -> LMISearch:
    tol = problem.tol
    w = np.ones(len(problem.Bs)) if weights is None else np.asarray(weights, float)
    score = _scorer(problem, w)
    tried: list[LMISolution] = []
    if not np.isfinite(lam_max) or lam_max <= 0:
        return LMISearch(best=None, tried=())
    grid = lam_max * np.geomspace(tol.lmi_search_lo, tol.lmi_search_hi, n_grid)

    def run(lam: float) -> float:
        sol = problem.solve(lam, w, attempt=attempt)
        tried.append(sol)
        return score(sol) if sol.verified else np.inf

    values = [run(l) for l in grid]
    k = int(np.argmin(values))
    if np.isfinite(values[k]):
        lo = grid[k - 1] if k > 0 else grid[k] * tol.lmi_search_below
        hi = grid[k + 1] if k + 1 < len(grid) else min(lam_max * tol.lmi_search_cap, grid[k] * tol.lmi_search_above)
        g = GOLDEN
        a, b = np.log(lo), np.log(hi)
        c1, c2 = b - g * (b - a), a + g * (b - a)
        f1, f2 = run(np.exp(c1)), run(np.exp(c2))
        for _ in range(n_refine):
            if f1 <= f2:
                b, c2, f2 = c2, c1, f1
                c1 = b - g * (b - a)
                f1 = run(np.exp(c1))
            else:
                a, c1, f1 = c1, c2, f2
                c2 = a + g * (b - a)
                f2 = run(np.exp(c2))
    good = [s for s in tried if s.verified]
    best = min(good, key=score) if good else None
    return LMISearch(best=best, tried=tuple(tried))
