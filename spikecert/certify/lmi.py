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
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from scipy.linalg import matrix_balance

from ..tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["LMIProblem", "LMISolution", "LMISearch", "search_decay_rate", "SOLVER_ATTEMPTS", "SOLVER_DESCRIPTION"]

EPS = np.finfo(float).eps
REGULARISATION = 1e-4

# Solver attempts, in order (cvxpy's advice on a failed solve: other settings, another
# solver); a decay-rate search moves to the next attempt only when none of its points
# verified.  Clarabel with its defaults; Clarabel with tighter tolerances, more
# iterations and stronger static regularisation; SCS (first order, re-verified like
# the others, so a loose point is refused, never accepted).
SOLVER_ATTEMPTS: tuple[tuple[str, str, dict], ...] = (
    ("Clarabel", cp.CLARABEL, {}),
    ("Clarabel (tight tolerances, max_iter 400)", cp.CLARABEL,
     dict(max_iter=400, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, static_regularization_constant=1e-7)),
    ("SCS (eps 1e-9)", cp.SCS, dict(eps_abs=1e-9, eps_rel=1e-9, max_iters=50_000)),
)
SOLVER_DESCRIPTION = "cvxpy: " + ", then ".join(name for name, _, _ in SOLVER_ATTEMPTS) + " (each point re-verified)"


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
    solver: str = ""  # which attempt of SOLVER_ATTEMPTS produced it

    def bound_sq(self, weights) -> float:
        """output_gain * sum_g mu_g S_g^2 / lam with ``weights`` = S_g^2: the squared
        bound on |C x| once V has settled (THEORY section 4)."""
        if not self.verified:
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
    """

    def __init__(self, A, channels, inputs, C, *, tol: Tolerances = DEFAULT_TOLERANCES) -> None:
        A = np.asarray(A, dtype=float)
        n = A.shape[0]
        # A channel with L = 0 is identically zero; keeping it would leave tau unbounded.
        channels = [c for c in channels if float(c[2]) > 0]
        self.n = n
        self.tol = tol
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
        self._build()

    def _build(self) -> None:
        n, m, k = self.n, len(self.Gs), len(self.Bs)
        self.lam = cp.Parameter(nonneg=True)
        self.weights = cp.Parameter(k, nonneg=True) if k else None
        self.Pv = cp.Variable((n, n), symmetric=True)
        self.tauv = cp.Variable(m, nonneg=True) if m else None
        self.muv = cp.Variable(k, nonneg=True) if k else None
        P, A = self.Pv, self.As
        top = A.T @ P + P @ A + self.lam * P
        for j in range(m):
            hh = np.outer(self.Hs[j], self.Hs[j]) * self.Ls[j] ** 2
            top = top + self.tauv[j] * hh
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
                    row.append(-self.tauv[a] * np.eye(1))
                else:
                    row.append(-self.muv[a - m] * np.eye(wa))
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
        objective = (self.weights @ self.muv if k else 0) + REGULARISATION * self.tv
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
        :data:`SOLVER_ATTEMPTS` and re-verify the returned point.

        ``weights`` (one per kept input group, >= 0) weight the objective; they are
        normalised to max 1 for conditioning (the minimiser does not change).  Every
        point is re-verified the same way, whichever solver produced it.
        """
        self.lam.value = float(lam)
        if self.weights is not None:
            w = np.ones(len(self.Bs)) if weights is None else np.asarray(weights, float)
            self.weights.value = w / w.max() if w.max() > 0 else np.ones_like(w)
        name, solver, options = SOLVER_ATTEMPTS[attempt]
        return self._attempt(lam, name, solver, options)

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
        name, solver, options = SOLVER_ATTEMPTS[attempt]
        return self._attempt(lam, name, solver, options, problem=problem)

    def _attempt(self, lam: float, name: str, solver: str, options: dict, problem=None) -> LMISolution:
        problem = self.problem if problem is None else problem
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the status is inspected below
                problem.solve(solver=solver, **options)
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
        tau = np.maximum(self.tauv.value, 0.0) if self.tauv is not None else np.zeros(0)
        mu = np.maximum(self.muv.value, 0.0) if self.muv is not None else np.zeros(0)
        if not (np.all(np.isfinite(Ps)) and np.all(np.isfinite(tau)) and np.all(np.isfinite(mu))):
            return LMISolution(lam=lam, verified=False, solver_status="non_finite",
                               message=f"{name} returned a non-finite point", solver=name)
        M = self.matrix(Ps, tau, mu, lam)
        max_eig = float(np.linalg.eigvalsh(M)[-1])
        nrm = float(np.linalg.norm(M, "fro")) + float(np.linalg.norm(self.As, "fro") * np.linalg.norm(Ps, "fro"))
        slack = max(8 * M.shape[0] * EPS * nrm, self.tol.lmi_verify * float(np.linalg.norm(M, "fro")))
        p_eigs = np.linalg.eigvalsh(Ps)
        ok = max_eig <= -slack and p_eigs[0] > 8 * self.n * EPS * p_eigs[-1]
        # Back to original coordinates: P = D^-1 Ps D^-1.
        dinv = 1.0 / self.scale
        P = dinv[:, None] * Ps * dinv[None, :]
        Pinv_s = np.linalg.inv(Ps)
        out_gain = float(np.linalg.eigvalsh(self.Cs @ Pinv_s @ self.Cs.T)[-1]) * (1 + 1e-10) if self.C.size else 0.0
        p_max = float(np.linalg.eigvalsh(P)[-1]) * (1 + 1e-10)
        msg = (f"verified ({name}): max eig of the LMI matrix {max_eig:.3e} <= -{slack:.1e}" if ok
               else f"re-verification failed ({name}): max eig of the LMI matrix {max_eig:.3e} > -{slack:.1e} "
                    "(or P not positive definite); the solver's point is not a certificate")
        return LMISolution(lam=lam, verified=bool(ok), solver_status=str(status), message=msg, P=P, tau=tau,
                           mu=mu, max_eig=max_eig, slack=slack, output_gain=out_gain, p_max=p_max, solver=name)


@dataclass(frozen=True)
class LMISearch:
    """The best verified solution over the decay-rate search, and what was tried."""

    best: LMISolution | None
    tried: tuple[LMISolution, ...] = field(default_factory=tuple)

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


def search_decay_rate(problem: LMIProblem, lam_max: float, *, weights=None, n_grid: int = 8,
                      n_refine: int = 5) -> LMISearch:
    """Minimise ``solution.bound_sq(weights)`` over lambda in (0, lam_max).

    A log-spaced grid followed by golden-section refinement around the best
    verified point.  Only verified solutions count.  When no point of the search
    verifies, the whole search is run again with the next solver attempt of
    :data:`SOLVER_ATTEMPTS` (other Clarabel settings, then SCS); what every attempt
    returned is kept in ``tried``.
    """
    tried: list[LMISolution] = []
    for attempt in range(len(SOLVER_ATTEMPTS)):
        search = _search_once(problem, lam_max, weights, n_grid, n_refine, attempt)
        tried.extend(search.tried)
        if search.verified or not search.tried:
            return LMISearch(best=search.best, tried=tuple(tried))
        if all(s.solver_status in ("infeasible",) for s in search.tried):
            break  # every decay rate reported infeasible: another solver will not change that
    return LMISearch(best=None, tried=tuple(tried))


def _search_once(problem: LMIProblem, lam_max: float, weights, n_grid: int, n_refine: int,
                 attempt: int) -> LMISearch:
    w = np.ones(len(problem.Bs)) if weights is None else np.asarray(weights, float)
    score = (lambda s: s.bound_sq(w)) if len(problem.Bs) else (lambda s: s.output_gain * s.p_max)
    tried: list[LMISolution] = []
    if not np.isfinite(lam_max) or lam_max <= 0:
        return LMISearch(best=None, tried=())
    grid = lam_max * np.geomspace(0.01, 0.97, n_grid)

    def run(lam: float) -> float:
        sol = problem.solve(lam, w, attempt=attempt)
        tried.append(sol)
        return score(sol) if sol.verified else np.inf

    values = [run(l) for l in grid]
    k = int(np.argmin(values))
    if np.isfinite(values[k]):
        lo = grid[k - 1] if k > 0 else grid[k] / 2
        hi = grid[k + 1] if k + 1 < len(grid) else min(lam_max * 0.995, grid[k] * 1.02)
        g = (np.sqrt(5) - 1) / 2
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
