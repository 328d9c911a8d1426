"""Threshold allocation for a fixed loop (issue 11): the E-box model and its convex
program.

The E-box route of certify (THEORY 4, :func:`spikecert.certify.routes.ebox_route`)
bounds limsup |r_k| for the rows r = (x_p; z) by

    spike_k(Delta) + other_k,   spike_k = max(up_k . Delta, down_k . Delta),

with Delta the 2 n_y neuron thresholds (amplitude = threshold, the initial potentials
fixed fractions of the threshold) and up, down >= 0 the positive and negative kernel
integrals against the error box; the sector terms close it linearly,
x_lim = T (spike + other) with T = [I, P_xq (I - M)^-1] >= 0 (LTI loops: T = I).  The
certified rate of neuron (i, l) is at most max(0, +-y0_i + |C_p,i| x_lim + sup|w_i|) /
Delta_il (check 9 from the E-box bound).

In the logarithms u of the free thresholds (Delta = exp(G u), G the sharing matrix)
every one of these is a nonnegative sum of exponentials of affine functions of u, or a
maximum of such sums: convex.  So the model's problem

    minimise sum_n w_n rate_n(u)  subject to  |x_lim(u)|_2 <= U (and the other targets),
    log lo <= u <= log hi

is convex.  A neuron that cannot fire once the transient has decayed (an output offset
larger than any reach the target allows), or with the measured objective one whose
signal mass is zero, keeps at least its partner's threshold: in the model a smaller one
only narrows the error box, and it would buy spikes that no figure counts (a transient
burst, or a noise or offset error the baseline does not have). The problem is solved
to its global optimum (cvxpy, exponential cone, Clarabel) and re-evaluated in numpy.
certify's own bound is never above the model's (the model is its E-box route without
the refinements of THEORY 4.2), so the model's optimum is a feasible start;
:func:`spikecert.synthesis.evaluate.Evaluator.scale_up` then uses the
refinements' slack with certify's exact bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..certify import routes
from ..certify.signals import analyse_signal
from ..errors import NumericalError, SpikecertError
from ..model import ClosedLoop, LoweredLoop
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .problem import Target, ThresholdFreedom, sensor_encoder

__all__ = ["RateModel", "rate_model", "Allocation", "allocate", "InfeasibleTarget"]

#: Relative slack of the model's constraints after the solver (the solver's own
#: tolerance): the numpy re-evaluation accepts a solution whose constraints hold to
#: this, and shrinks the thresholds until they hold exactly otherwise.
SOLVER_SLACK = 1e-6
#: Largest number of halvings of the solver's thresholds before giving up on a solution
#: that the numpy re-evaluation refuses.
MAX_SHRINKS = 60


class InfeasibleTarget(SpikecertError):
    """The target is below what the loop can certify with the allowed thresholds (the
    message gives the floor: the bound at the smallest thresholds)."""


@dataclass(frozen=True)
class RateModel:
    """The E-box model of one loop's bounds and certified rates as functions of the
    2 n_y neuron thresholds (module docstring).

    ``transient``: LTI loops with initial conditions, the envelope's decaying part at the
    target's time T from the largest initial deviation (min over the family), and
    ``other_all`` the noise and disturbance sup parts of its b; None otherwise.
    """

    up: np.ndarray  # R x N
    down: np.ndarray  # R x N
    other: np.ndarray  # R: limsup parts of the noise and disturbance
    other_all: np.ndarray  # R: sup parts
    T: np.ndarray  # n_p x R closure
    C_abs: np.ndarray  # n_y x n_p
    w_sup: np.ndarray  # n_y
    y0: np.ndarray  # n_y
    lti: bool
    transient: float | None = None

    @property
    def n_neurons(self) -> int:
        return self.up.shape[1]

    def spike(self, d: np.ndarray) -> np.ndarray:
        d = np.asarray(d, float).reshape(-1)
        return np.maximum(self.up @ d, self.down @ d)

    def x_lim(self, d: np.ndarray) -> np.ndarray:
        """Model limsup |x_p,k| per plant state."""
        return self.T @ (self.spike(d) + self.other)

    def ultimate(self, d: np.ndarray) -> float:
        return float(np.linalg.norm(self.x_lim(d)))

    def envelope_at(self, d: np.ndarray) -> float | None:
        """Model envelope at the target's transient time (LTI only)."""
        if self.transient is None:
            return None
        return float(np.linalg.norm(self.T @ (self.spike(d) + self.other_all))) + self.transient

    def rates(self, d: np.ndarray) -> np.ndarray:
        """Model certified rate of each neuron (row-major as the thresholds)."""
        d = np.asarray(d, float).reshape(-1)
        reach = self.C_abs @ self.x_lim(d) + self.w_sup
        pos = np.maximum(0.0, self.y0 + reach)
        neg = np.maximum(0.0, -self.y0 + reach)
        return np.stack([pos, neg], axis=1).reshape(-1) / d

    def meets(self, d: np.ndarray, target: Target, slack: float = 0.0) -> bool:
        """Whether the model's bounds at ``d`` meet ``target`` (to a relative ``slack``)."""
        x = self.x_lim(d)
        ok = target.ultimate_bound is None or float(np.linalg.norm(x)) <= target.ultimate_bound * (1 + slack)
        if target.components is not None:
            ok = ok and bool(np.all(x <= target.components * (1 + slack)))
        if target.outputs is not None:
            ok = ok and bool(np.all(self.C_abs @ x <= target.outputs * (1 + slack)))
        env = self.envelope_at(d)
        if target.transient is not None and env is not None:
            ok = ok and env <= target.transient[1] * (1 + slack)
        return ok


def rate_model(loop: ClosedLoop, low: LoweredLoop | None = None, *, transient_time: float | None = None,
               x0s: np.ndarray | None = None, tol: Tolerances = DEFAULT_TOLERANCES) -> RateModel:
    """The E-box model of ``loop`` (its thresholds do not enter; its amplitude ratios and
    initial-potential fractions do).

    Raises
    ------
    NumericalError
        When a kernel cannot be bounded (e.g. the closed loop is not Hurwitz) or the
        sector terms do not close (spectral radius >= 1).
    """
    low = loop.lower() if low is None else low
    A = low.linear_blocks()["A"]
    abscissa = float(np.max(np.linalg.eigvals(A).real)) if A.size else -math.inf
    if not abscissa < 0:
        raise NumericalError(f"the closed loop (plant, decoder, controller) is not stable: the spectral abscissa of "
                             f"its linear part is {abscissa:.4g} >= 0", stage="E-box model")
    noise = tuple(analyse_signal(low.loop.noise, "noise", tol=tol))
    dist = tuple(analyse_signal(low.loop.disturbance, "disturbance", tol=tol))
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        pk = routes._peak_kernels(low, noise, dist, tol)
    n_p = pk.n_p
    enc = sensor_encoder(loop)
    f = enc.initial_potential / enc.thresholds  # fractions of the threshold, n_y x 2
    f1, f2 = f[:, 0], f[:, 1]
    # hi_j = (1 - f1) d_j+ + f2 d_j-,  -lo_j = f1 d_j+ + (1 - f2) d_j-  (Encoder.error_box)
    n_y = enc.n_y
    Hi = np.zeros((n_y, 2 * n_y))
    Lo = np.zeros((n_y, 2 * n_y))
    for j in range(n_y):
        Hi[j, 2 * j], Hi[j, 2 * j + 1] = 1 - f1[j], f2[j]
        Lo[j, 2 * j], Lo[j, 2 * j + 1] = f1[j], 1 - f2[j]
    up = pk.pos @ Hi + pk.neg @ Lo
    down = pk.pos @ Lo + pk.neg @ Hi
    R = up.shape[0]
    if pk.Pq.shape[1] == 0:
        T = np.eye(n_p, R)
    else:
        M = pk.Pq[n_p:]
        rho = float(np.max(np.abs(np.linalg.eigvals(M))))
        if not rho < 1:
            raise NumericalError(f"the sector terms do not close (small-gain spectral radius {rho:.4g} >= 1)",
                                 stage="E-box model")
        inv = np.linalg.inv(np.eye(M.shape[0]) - M)
        if np.any(inv < 0) or not np.all(np.isfinite(inv)):
            raise NumericalError("the small-gain closure is ill-conditioned ((I - M)^-1 not >= 0)",
                                 stage="E-box model")
        T = np.hstack([np.eye(n_p), pk.Pq[:n_p] @ inv])
    w_sup = np.array([c.sup for c in noise]) if noise else np.zeros(n_y)
    transient = None
    if transient_time is not None and x0s is not None and pk.Pq.shape[1] == 0:
        (c, sigma), further = routes.lti_envelope_family(pk.A, pk.C, transient_time, tol)
        r0 = float(max(np.linalg.norm(x) for x in x0s))
        transient = min(ck * np.exp(-sk * transient_time) * r0 for ck, sk in [(c, sigma), *further])
    for name, arr in (("up", up), ("down", down), ("T", T)):
        if not np.all(np.isfinite(arr)):
            raise NumericalError(f"the E-box model's {name} is not finite", stage="E-box model")
    return RateModel(up=up, down=down, other=pk.n_lim + pk.d_lim, other_all=pk.n_all + pk.d_all, T=T,
                     C_abs=np.abs(low.C_p), w_sup=w_sup, y0=np.asarray(low.y0, float), lti=pk.Pq.shape[1] == 0,
                     transient=transient)


@dataclass(frozen=True)
class Allocation:
    """The model optimum: the neuron thresholds (n_y x 2), the model's certified
    ultimate bound and weighted rate there, the solver's status and, with a signal
    mass, the predicted measured rate."""

    thresholds: np.ndarray
    ultimate: float
    rate: float
    status: str
    predicted: float | None = None  # the predicted measured rate, with a signal mass

    @property
    def score(self) -> float:
        """What the allocation minimised: the predicted measured rate, else the model's
        certified rate."""
        return self.rate if self.predicted is None else self.predicted


def _frozen(model: RateModel, target: Target) -> np.ndarray:
    """Neurons that cannot fire once the transient has decayed at any point meeting the
    target (their +-y0 exceeds the largest reach the target allows): N booleans."""
    n_p = model.T.shape[0]
    cap = np.full(n_p, np.inf)
    if target.ultimate_bound is not None:
        cap = np.minimum(cap, target.ultimate_bound)
    if target.components is not None:
        cap = np.minimum(cap, target.components)
    with np.errstate(invalid="ignore"):  # 0 * inf: a state the output does not see
        reach = np.where(model.C_abs > 0, model.C_abs * cap[None, :], 0.0).sum(axis=1) + model.w_sup
    if target.outputs is not None:
        reach = np.minimum(reach, target.outputs + model.w_sup)
    with np.errstate(invalid="ignore"):
        pos = model.y0 + reach <= 0
        neg = -model.y0 + reach <= 0
    return np.stack([pos, neg], axis=1).reshape(-1)


def allocate(model: RateModel, target: Target, freedom: ThresholdFreedom, weights: np.ndarray,
             mass: np.ndarray | None = None) -> Allocation:
    """The model's optimal thresholds for ``target`` (module docstring).

    With ``mass`` (the signal mass per neuron, :func:`.measure.signal_mass`) the objective
    is the predicted measured rate sum_n w_n m_n / Delta_n instead of the certified one;
    the constraints are the same certified target.

    Raises
    ------
    InfeasibleTarget
        When no thresholds in the allowed range meet the target in the model (the
        message gives the model's floor at the smallest thresholds).
    NumericalError
        When the solver fails on a problem that is feasible.
    """
    import cvxpy as cp

    n_y = model.C_abs.shape[0]
    G = freedom.groups(n_y)
    lo, hi = np.log(freedom.lo), np.log(freedom.hi)
    d_min = G @ np.full(G.shape[1], freedom.lo)
    if not model.meets(d_min, target):
        raise InfeasibleTarget(_floor_text(model, d_min, target, freedom))
    u = cp.Variable(G.shape[1])
    Gu = G @ u
    neurons = cp.exp(Gu)

    def spike(vec):
        return cp.maximum(model.up @ vec, model.down @ vec)

    x_lim = model.T @ spike(neurons) + model.T @ model.other
    cons = [u >= lo, u <= hi]
    if target.ultimate_bound is not None:
        cons.append(cp.norm(x_lim, 2) <= target.ultimate_bound)
    if target.components is not None:
        fin = np.isfinite(target.components)
        cons.append(x_lim[fin] <= target.components[fin])
    if target.outputs is not None:
        fin = np.isfinite(target.outputs)
        cons.append((model.C_abs @ x_lim)[fin] <= target.outputs[fin])
    if target.transient is not None and model.transient is not None:
        env = cp.norm(model.T @ spike(neurons) + model.T @ model.other_all, 2) + model.transient
        cons.append(env <= target.transient[1])
    w = np.repeat(np.asarray(weights, float), 2)
    frozen = _frozen(model, target)
    idle = frozen if mass is None else frozen | (np.asarray(mass, float) <= 0)
    for k in np.flatnonzero(idle):  # a smaller threshold would only buy spikes no figure counts
        cons.append(Gu[int(k)] >= Gu[int(k) ^ 1])
    terms = []
    if mass is not None:
        terms += [w[n] * float(mass[n]) * cp.exp(-Gu[n]) for n in range(model.n_neurons) if w[n] * mass[n] > 0]
    for n in range(model.n_neurons):
        if mass is not None or frozen[n] or w[n] == 0:
            continue
        i, sign = n // 2, (1.0 if n % 2 == 0 else -1.0)
        coef = model.C_abs[i] @ model.T  # R: the reach's weights on the rows
        shifted = cp.exp(Gu - Gu[n])  # Delta / Delta_n
        const = float(coef @ model.other + sign * model.y0[i] + model.w_sup[i])
        terms.append(w[n] * (coef @ spike(shifted) + max(const, 0.0) * cp.exp(-Gu[n])))
    objective = cp.Minimize(cp.sum(cp.hstack(terms))) if terms else cp.Minimize(-cp.sum(u))
    prob = cp.Problem(objective, cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise NumericalError(f"did not solve: {exc}", stage="threshold allocation") from None
    # An inaccurate solve is fine here: the solution is only a candidate.  It is re-checked
    # in numpy below and every figure the design reports is certify's own bound at it.
    if u.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        raise NumericalError(f"did not solve (solver status {prob.status})", stage="threshold allocation")
    d = G @ np.exp(np.clip(u.value, lo, hi))
    shrinks = 0
    while not model.meets(d, target):  # the solver's tolerance: shrink until the model's bounds hold exactly
        if shrinks >= MAX_SHRINKS:
            raise NumericalError("the solution does not meet the target in the model", stage="threshold allocation")
        d = np.maximum(d * (1 - SOLVER_SLACK) ** (2 ** shrinks), d_min)
        shrinks += 1
    predicted = None if mass is None else float(np.sum(w * np.asarray(mass, float) / d))
    return Allocation(thresholds=d.reshape(n_y, 2), ultimate=model.ultimate(d), rate=float(w @ model.rates(d)),
                      status=str(prob.status), predicted=predicted)


def _floor_text(model: RateModel, d_min: np.ndarray, target: Target, freedom: ThresholdFreedom) -> str:
    """Why the smallest thresholds miss the target: each part of it that fails, with the
    model's value there, and the noise's share of the bound."""
    x = model.x_lim(d_min)
    misses = []
    if target.ultimate_bound is not None and not np.linalg.norm(x) <= target.ultimate_bound:
        misses.append(f"limsup |x_p| >= {np.linalg.norm(x):.4g} > {target.ultimate_bound:.4g}")
    if target.components is not None:
        for k in np.flatnonzero(~(x <= target.components)):
            misses.append(f"limsup |x_p,{k + 1}| >= {x[k]:.4g} > {target.components[k]:.4g}")
    if target.outputs is not None:
        y = model.C_abs @ x
        for i in np.flatnonzero(~(y <= target.outputs)):
            misses.append(f"limsup |y_{i + 1} - y0_{i + 1}| >= {y[i]:.4g} > {target.outputs[i]:.4g}")
    env = model.envelope_at(d_min)
    if target.transient is not None and env is not None and not env <= target.transient[1]:
        misses.append(f"envelope at t = {target.transient[0]:g} >= {env:.4g} > {target.transient[1]:.4g}")
    noise = float(np.linalg.norm(model.T @ model.other))
    return (f"the target is out of reach of this loop with thresholds >= {freedom.lo:g}: at the smallest "
            f"thresholds the E-box bound gives {'; '.join(misses) or 'a miss'} (noise and disturbance alone "
            f"limsup |x_p| {noise:.4g}); raise the target or lower design.thresholds.min, or let the decoder "
            "and controller change (design.decoder, design.controller)")
