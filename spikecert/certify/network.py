"""The compositional certificate of a network (THEORY 10.2, Theorem 10.1, Lemma 10.3).

Per agent (per distinct local system: a repeated template is computed once), with the
agent's incoming links open and every integral a verified upper bound
(``kernels.l1_parts``):

* gamma: the L1 norm from each received signal (the kernels of every channel carrying
  it summed first) to each of the agent's signal and performance rows;
* eta+-: the positive and negative parts of the measure of -r exp(A_k u) J_lc (density
  r A_k exp(A_k u) (-J_lc), atom -r J_lc) for every received channel (l, c): the
  error-box gains;
* nu: the disturbance's response (``signals.response_bounds``;
  its all-time and limsup forms) plus, on a signal row, its measurement noise bound;
* theta: sup_t |r exp(A_k t) X_k(0)| <= c_r |X_k(0)| (``kernels.semigroup_bounds``).

Gamma (signals x signals, scipy.sparse) ties them: Y = (I - Gamma)^-1 (theta + b + nu)
bounds every encoded signal for all t when rho(Gamma) < 1, verified by Lemma 10.3's
test on a super-solution y in upward-rounded arithmetic (:func:`verified_fixed_point`).
Cost: one kernel computation per distinct agent, then sparse sweeps linear in links.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import NumericalError
from ..model.network import AgentBlock, Network
from ..model.signals import Signal
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .bounds import box_response
from .kernels import exp_bound, l1_parts, reuse, semigroup_bounds
from .result import jsonable
from .signals import analyse_signal, response_bounds

if TYPE_CHECKING:  # pragma: no cover
    from .result import Certificate

__all__ = ["MONOLITHIC_MAX_STATES", "NETWORK_CERTIFICATE_FORMAT", "NETWORK_CERTIFICATE_VERSION", "AgentGains",
           "FixedPoint", "MonolithicBounds", "NetworkCertificate", "NetworkCheck", "agent_gains", "certify_network",
           "collatz_wielandt", "exogenous_bounds", "loop_certificate",
           "monolithic_bounds", "monolithic_route", "perron_vector", "verified_fixed_point"]

NETWORK_CERTIFICATE_FORMAT = "spikecert.network-certificate"
NETWORK_CERTIFICATE_VERSION = 1
#: The monolithic bounds run beside the compositional ones up to this many stacked states
#: (their kernels are integrals of the whole network's matrix: THEORY 10.3, *Cost*).
MONOLITHIC_MAX_STATES = 64

_U = 2.0 ** -53  # unit roundoff of float64 (round to nearest)
_ETA = 2.0 ** -1074  # the smallest subnormal


def _up(x: np.ndarray | float) -> np.ndarray:
    """An upper bound of the exact result of the one rounded operation that gave x >= 0."""
    return np.nextafter(np.asarray(x, float) * (1 + 4 * _U) + _ETA, np.inf)


def _down(x: np.ndarray) -> np.ndarray:
    """A lower bound of the exact result of the one rounded operation that gave x >= 0."""
    return np.maximum(np.nextafter(np.asarray(x, float) * (1 - 4 * _U) - _ETA, -np.inf), 0.0)


def _matvec(G: sp.csr_matrix, y: np.ndarray, direction: str) -> np.ndarray:
    """Gamma y for Gamma, y >= 0, rounded up (or down): a row of n nonzeros is a sum of n
    products, within gamma_{n+1} = (n+1) u / (1 - (n+1) u) of the float result (Higham 3.5)."""
    z = G @ y
    n = np.diff(G.indptr).astype(float) + 1
    g = n * _U / (1 - n * _U)
    return _up(z * (1 + g)) if direction == "up" else _down(z * (1 - g))


@dataclass(frozen=True)
class AgentGains:
    """One local system's verified kernel gains (rows: the agent's signal rows, then its
    performance rows; columns of ``gamma`` the received signals, of ``eta_*`` the
    received channels), and ``c0`` per row: sup_t ||r exp(A_k t)||."""

    gamma: np.ndarray
    eta_pos: np.ndarray
    eta_neg: np.ndarray
    c0: np.ndarray


def agent_gains(block: AgentBlock, groups: np.ndarray, *, tol: Tolerances = DEFAULT_TOLERANCES) -> AgentGains:
    """The kernel gains of one agent (module docstring); ``groups[c]``: the received
    signal that channel c carries (channels carrying one signal have their kernels summed
    before the norm, THEORY 10.2)."""
    A, J = block.A, block.J
    R = np.vstack([block.S, block.P])
    n_g = int(groups.max()) + 1 if groups.size else 0
    incidence = np.zeros((J.shape[1], n_g))
    incidence[np.arange(J.shape[1]), groups] = 1.0
    pos, neg = l1_parts(A, J @ incidence, R, tol=tol)
    eta_pos, eta_neg = l1_parts(A, -J, R @ A, tol=tol)
    atom = R @ -J
    c0 = np.empty(R.shape[0])
    for i, r in enumerate(R):
        cands = semigroup_bounds(A, r[None, :], tol=tol)
        c0[i] = min((c for c, _ in cands), default=exp_bound(A, tol=tol).kappa * float(np.linalg.norm(r)))
    return AgentGains(gamma=pos + neg, eta_pos=eta_pos + np.maximum(atom, 0), eta_neg=eta_neg + np.maximum(-atom, 0),
                      c0=c0)


def exogenous_bounds(block: AgentBlock, disturbance: Signal, noise: np.ndarray, *,
                     tol: Tolerances = DEFAULT_TOLERANCES) -> tuple[np.ndarray, np.ndarray]:
    """nu per row (signal rows, then performance rows), all time and limsup: the
    disturbance's response (``signals.response_bounds``) plus, on a signal row, its
    measurement noise bound (no dynamics: it enters the encoder directly)."""
    R = np.vstack([block.S, block.P])
    channels = analyse_signal(disturbance, "disturbance", tol=tol)
    nu_lim, nu = response_bounds(block.A, block.F, R, channels, tol=tol)
    direct = np.concatenate([noise, np.zeros(block.P.shape[0])])
    return nu + direct, nu_lim + direct


@dataclass(frozen=True)
class FixedPoint:
    """Lemma 10.3: ``y`` with (Gamma^ y)_s < y_s and (Gamma^ y + beta^)_s <= y_s, rounded up,
    when ``verified``; ``ratio`` = max_s (Gamma^ y)_s / y_s (< 1 proves rho < 1)."""

    y: np.ndarray
    verified: bool
    ratio: float
    sweeps: int


#: The positive floor delta of :func:`verified_fixed_point`, relative to max beta (and at
#: least FIXED_POINT_FLOOR_MIN): it makes every entry of y - Gamma y positive.
FIXED_POINT_FLOOR_REL = 1e-9
FIXED_POINT_FLOOR_MIN = 1e-12
#: The least entry of :func:`perron_vector`'s iterate (no entry of a Perron vector is 0).
PERRON_FLOOR = 1e-300


def verified_fixed_point(G: sp.csr_matrix, beta: np.ndarray) -> FixedPoint:
    """A super-solution y of y >= Gamma y + beta, checked in upward-rounded arithmetic
    (THEORY Lemma 10.3): a sparse direct solve of (I - Gamma) y = beta + delta (delta a
    small positive floor that makes every entry of y - Gamma y positive), then the test."""
    n = G.shape[0]
    floor = FIXED_POINT_FLOOR_REL * max(float(beta.max(initial=0.0)), FIXED_POINT_FLOOR_MIN)
    rhs = beta + floor
    try:
        with np.errstate(all="ignore"):
            y = spla.spsolve(sp.identity(n, format="csc") - G.tocsc(), rhs) if n > 1 else \
                rhs / (1 - G.toarray().ravel())
    except (RuntimeError, ValueError):  # a singular I - Gamma: rho(Gamma) = 1 exactly
        y = np.full(n, np.nan)
    y = np.atleast_1d(np.asarray(y, float))
    if not np.all(np.isfinite(y)) or np.any(y <= 0):
        return FixedPoint(y=y, verified=False, ratio=math.inf, sweeps=0)
    # one sweep of the monotone iteration y <- Gamma y + beta + delta pushes rounding from the solve upward
    y = np.maximum(y, _up(_matvec(G, y, "up") + rhs))
    gy = _matvec(G, y, "up")
    ok = bool(np.all(gy < y) and np.all(_up(gy + beta) <= y))
    return FixedPoint(y=y, verified=ok, ratio=float(np.max(gy / y)), sweeps=1)


def perron_vector(G: sp.csr_matrix, iterations: int = 400) -> np.ndarray:
    """An approximate Perron vector of Gamma >= 0: the iteration v <- v + Gamma v
    (I + Gamma has Gamma's Perron vector and no periodicity: a ring's cyclic Gamma too)."""
    v = np.ones(G.shape[0])
    for _ in range(iterations):
        v = v + G @ v
        v = np.maximum(v / v.max(), PERRON_FLOOR)
    return v


def collatz_wielandt(G: sp.csr_matrix, v: np.ndarray) -> tuple[float, float]:
    """[min_s (Gamma v)_s / v_s, max_s (Gamma v)_s / v_s] for v > 0, in directed rounding:
    rho(Gamma) lies in it (Collatz-Wielandt; the lower end holds for every Gamma >= 0)."""
    if G.shape[0] == 0:
        return 0.0, 0.0
    return float(np.min(_matvec(G, v, "down") / _up(v))), float(np.max(_matvec(G, v, "up") / _down(v)))


@dataclass(frozen=True)
class NetworkCheck:
    """One check line: id, status (pass / fail), margin, detail, THEORY reference."""

    id: str
    status: str
    margin: float | None
    detail: str
    reference: str


@dataclass(frozen=True)
class NetworkCertificate:
    """The compositional certificate of a network (THEORY 10.2, 10.10).

    ``checks``: every agent's A_k Hurwitz and ``network_small_gain``; the bounds (None
    unless every check passed): ``signal_bound`` Y and ``signal_limsup`` Y^lim per signal
    (``signals``: (agent, row) pairs), ``state_bound`` / ``state_limsup`` per agent and
    plant state, ``dwell_time`` / ``dwell_time_limsup`` per link (its channels x 2 neurons),
    ``disagreement`` / ``disagreement_limsup`` per agent and plant state the bound on
    |x_p,k - x_p,mean| that follows from the state bounds (THEORY 10.6 (b); None unless
    every agent has as many plant states and N >= 2).
    """

    name: str
    checks: tuple[NetworkCheck, ...]
    signals: tuple[tuple[int, int], ...]
    n_agents: int
    n_links: int
    n_templates: int
    gamma_nnz: int
    rho_bracket: tuple[float, float]
    signal_bound: np.ndarray | None
    signal_limsup: np.ndarray | None
    state_bound: tuple[np.ndarray, ...] | None
    state_limsup: tuple[np.ndarray, ...] | None
    dwell_time: tuple[np.ndarray, ...] | None
    dwell_time_limsup: tuple[np.ndarray, ...] | None
    wall_time_s: float
    monolithic: "MonolithicBounds | None" = None
    disagreement: tuple[np.ndarray, ...] | None = None
    disagreement_limsup: tuple[np.ndarray, ...] | None = None

    @property
    def passed(self) -> bool:
        return all(c.status == "pass" for c in self.checks)

    def comparison(self) -> dict | None:
        """Per agent, compositional / monolithic (the largest ratio over its plant states)
        of the all-time bounds and of the limsup bounds (the least monolithic one:
        :attr:`MonolithicBounds.limsup`), and which is tighter in the limsup (ratio > 1:
        the monolithic); None unless both routes gave bounds."""
        mono = self.monolithic
        if mono is None or self.state_bound is None or self.state_limsup is None or mono.state_bound is None:
            return None
        limsup = mono.limsup
        assert limsup is not None  # given with state_bound
        with np.errstate(divide="ignore", invalid="ignore"):
            sup = [float(np.max(c / m)) for c, m in zip(self.state_bound, mono.state_bound)]
            lim = [float(np.max(c / m)) for c, m in zip(self.state_limsup, limsup)]
        return dict(state_ratio=sup, limsup_ratio=lim,
                    tighter=["monolithic" if r > 1 else "compositional" if r < 1 else "equal" for r in lim])

    def to_dict(self) -> dict:
        """The certificate as a JSON document (``spikecert.network-certificate`` v1,
        docs/schema/network-certificate.schema.json; a non-finite float, the dwell time of a
        neuron that never fires, is the string ``"inf"``)."""
        from .. import __version__

        bounds = None
        if self.signal_bound is not None:
            bounds = dict(signal=self.signal_bound, signal_limsup=self.signal_limsup, state=self.state_bound,
                          state_limsup=self.state_limsup, dwell_time=self.dwell_time,
                          dwell_time_limsup=self.dwell_time_limsup, disagreement=self.disagreement,
                          disagreement_limsup=self.disagreement_limsup)
        return jsonable({
            "format": NETWORK_CERTIFICATE_FORMAT, "version": NETWORK_CERTIFICATE_VERSION, "spikecert": __version__,
            "name": self.name, "route": "compositional", "verdict": "certified" if self.passed else "not_certified",
            "checks": [dict(id=c.id, status=c.status, margin=c.margin, detail=c.detail, reference=c.reference)
                       for c in self.checks],
            "network": dict(agents=self.n_agents, links=self.n_links, templates=self.n_templates,
                            signals=[list(s) for s in self.signals], gamma_nonzeros=self.gamma_nnz,
                            rho_bracket=list(self.rho_bracket)),
            "bounds": bounds,
            "monolithic": None if self.monolithic is None else self.monolithic.to_dict(),
            "comparison": self.comparison(),
            "wall_time_s": self.wall_time_s,
        })


@dataclass(frozen=True)
class _Terms:
    """One agent's share of the certificate: its template's gains, the global index of
    each signal it receives, its exogenous terms nu (all time, limsup), its transients
    theta and the boxes [lo, hi] of its received channels."""

    gains: AgentGains
    glob: list[int]
    nu: np.ndarray
    nu_lim: np.ndarray
    theta: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def _groups(net: Network, k: int, index: dict[tuple[int, int], int]) -> tuple[np.ndarray, list[int]]:
    """For agent k's received channels: the local group of each (channels carrying one
    signal share it) and the global signal of each group."""
    order: dict[int, int] = {}
    groups = []
    for i in net.incoming(k):
        lk = net.links[i]
        for r in lk.rows:
            s = index[(lk.sender, r)]
            groups.append(order.setdefault(s, len(order)))
    return np.array(groups, dtype=int), list(order)


def certify_network(net: Network, *, tol: Tolerances = DEFAULT_TOLERANCES,
                    monolithic: bool | None = None) -> NetworkCertificate:
    """The compositional certificate of ``net`` (THEORY Theorem 10.1, Lemma 10.3), and
    beside it the monolithic route (:func:`monolithic_route`, THEORY 10.1) when
    ``monolithic`` is True, or when it is None and the stacked network has at most
    ``MONOLITHIC_MAX_STATES`` (64) states.

    Raises
    ------
    NumericalError
        A kernel integral cannot be computed (a stiff agent the kernel code refuses).
    """
    t0 = time.perf_counter()
    signals = tuple(sorted({(lk.sender, r) for lk in net.links for r in lk.rows}))
    index = {s: i for i, s in enumerate(signals)}
    N = net.n_agents
    kernels: dict[bytes, AgentGains | None] = {}  # per distinct local system (a template); None: not Hurwitz
    margins: dict[bytes, float] = {}  # its decay margin -max Re eig A_k
    exo: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    agents: list[_Terms | None] = []  # per agent (None: its A_k is not Hurwitz)
    with reuse():
        for k in range(N):
            block = net.block(k)
            groups, glob = _groups(net, k, index)
            key = block.key() + groups.tobytes()
            if key not in kernels:
                margins[key] = margin = -float(np.max(np.linalg.eigvals(block.A).real))
                try:
                    kernels[key] = agent_gains(block, groups, tol=tol) if margin > 0 else None
                except NumericalError as exc:
                    raise NumericalError(f"agent {k} ({net.agents[k].name}): {exc}", stage="network certificate") \
                        from None
            g = kernels[key]
            a = net.agents[k]
            if g is None:
                agents.append(None)
                continue
            ekey = key + a.noise_bounds.tobytes() + repr(a.disturbance).encode()
            if ekey not in exo:
                exo[ekey] = exogenous_bounds(block, a.disturbance, a.noise_bounds, tol=tol)
            nu, nu_lim = exo[ekey]
            lo, hi = _boxes(net, k)
            agents.append(_Terms(g, glob, nu, nu_lim, g.c0 * float(np.linalg.norm(net.initial_state(k))), lo, hi))
    templates = len(kernels)
    bad = [k for k in range(N) if agents[k] is None]
    worst = min(margins.values())
    checks = [NetworkCheck(
        id="agent_hurwitz", status="fail" if bad else "pass", margin=worst,
        detail=(f"A_k not Hurwitz for agents {bad[:5]}{'...' if len(bad) > 5 else ''}" if bad else
                f"every A_k Hurwitz ({templates} distinct local systems)") + f": least decay margin {worst:.4g}",
        reference="THEORY 10.2 (every A_k Hurwitz)")]
    n_sig = len(signals)
    rows_i: list[int] = []
    cols_i: list[int] = []
    vals: list[float] = []
    beta = np.zeros(n_sig)
    beta_lim = np.zeros(n_sig)
    for k, terms in enumerate(agents):
        if terms is None:
            continue
        g, glob = terms.gains, terms.glob
        b = box_response(g.eta_pos, g.eta_neg, terms.lo, terms.hi)
        b_lim = (g.eta_pos + g.eta_neg) @ ((terms.hi - terms.lo) / 2)
        for r in range(net.agents[k].n_s):
            s = index.get((k, r))
            if s is None:
                continue
            beta[s] = terms.theta[r] + b[r] + terms.nu[r]
            beta_lim[s] = b_lim[r] + terms.nu_lim[r]
            for gi, s2 in enumerate(glob):
                if g.gamma[r, gi] > 0:
                    rows_i.append(s)
                    cols_i.append(s2)
                    vals.append(float(g.gamma[r, gi]))
    G = sp.csr_matrix((vals, (rows_i, cols_i)), shape=(n_sig, n_sig))
    G.sum_duplicates()
    v = perron_vector(G)
    rho_lo, rho_hi = collatz_wielandt(G, v)
    fp = fp_lim = None
    reference = "THEORY 10.2, Theorem 10.1 and Lemma 10.3"
    if bad:
        checks.append(NetworkCheck(id="network_small_gain", status="fail", margin=None,
                                   detail="not computed: an agent's A_k is not Hurwitz (agent_hurwitz)",
                                   reference=reference))
    else:
        fp = verified_fixed_point(G, beta)
        fp_lim = verified_fixed_point(G, beta_lim)
        ok = fp.verified and fp_lim.verified
        detail = (f"rho(Gamma) in [{rho_lo:.6g}, {rho_hi:.6g}] (Collatz-Wielandt); Gamma {n_sig}x{n_sig}, "
                  f"{G.nnz} nonzeros, {templates} templates; ")
        if ok:
            ratio = max(fp.ratio, fp_lim.ratio)
            margin = 1 - ratio
            detail += f"verified super-solution: max (Gamma y)/y = {ratio:.6g} < 1"
        elif rho_lo >= 1:
            margin = 1 - rho_lo
            top = np.argsort(-v, kind="stable")[:3]
            detail += (f"rho >= {rho_lo:.6g} >= 1: no small-gain certificate (largest Perron entries: "
                       + ", ".join(f"agent {signals[i][0]} row {signals[i][1]}" for i in top) + ")")
        else:
            margin = 0.0
            detail += "no verified super-solution y >= Gamma y + beta: rho(Gamma) < 1 not proven"
        checks.append(NetworkCheck(id="network_small_gain", status="pass" if ok else "fail", margin=margin,
                                   detail=detail, reference=reference))
    passed = all(c.status == "pass" for c in checks)
    state: list[np.ndarray] | None = None
    state_lim: list[np.ndarray] | None = None
    dwell: tuple[np.ndarray, ...] | None = None
    dwell_lim: tuple[np.ndarray, ...] | None = None
    if passed:
        assert fp is not None and fp_lim is not None
        state, state_lim = [], []
        for k, terms in enumerate(agents):
            assert terms is not None  # agent_hurwitz passed
            g, glob, lo, hi = terms.gains, terms.glob, terms.lo, terms.hi
            rows = slice(net.agents[k].n_s, None)
            b = box_response(g.eta_pos[rows], g.eta_neg[rows], lo, hi)
            b_lim = (g.eta_pos[rows] + g.eta_neg[rows]) @ ((hi - lo) / 2)
            state.append(_up(_up(_up(g.gamma[rows] @ fp.y[glob]) + b) + terms.nu[rows] + terms.theta[rows]))
            state_lim.append(_up(_up(g.gamma[rows] @ fp_lim.y[glob]) + b_lim + terms.nu_lim[rows]))
        dwell = tuple(_dwell(lk, fp.y, index) for lk in net.links)
        dwell_lim = tuple(_dwell(lk, fp_lim.y, index) for lk in net.links)
    if monolithic is None:
        monolithic = int(net.offsets()[-1]) <= MONOLITHIC_MAX_STATES
    mono = monolithic_route(net, tol=tol) if monolithic else None
    return NetworkCertificate(
        name=net.name, checks=tuple(checks), signals=signals, n_agents=N, n_links=len(net.links),
        n_templates=templates, gamma_nnz=int(G.nnz), rho_bracket=(rho_lo, rho_hi),
        signal_bound=fp.y if passed and fp is not None else None,
        signal_limsup=fp_lim.y if passed and fp_lim is not None else None,
        state_bound=None if state is None else tuple(state),
        state_limsup=None if state_lim is None else tuple(state_lim),
        dwell_time=dwell, dwell_time_limsup=dwell_lim, wall_time_s=time.perf_counter() - t0,
        monolithic=mono, disagreement=_disagreement(net, state), disagreement_limsup=_disagreement(net, state_lim))


def _disagreement(net: Network, bounds: list[np.ndarray] | None) -> tuple[np.ndarray, ...] | None:
    """THEORY 10.6 (b): |x_k - x_mean| <= (1 - 1/N) X_k + (1/N) sum_{j != k} X_j per plant
    state, from the per-agent bounds X (rounded up); None without bounds, for one agent, or
    when the agents have different numbers of plant states."""
    if bounds is None or net.n_agents < 2 or len({a.n_p for a in net.agents}) != 1:
        return None
    N = net.n_agents
    X = np.array(bounds)  # N x n_p, >= 0
    total = _up(X.sum(axis=0) * (1 + N * _U / (1 - N * _U)))  # a sum of N terms (Higham 3.5)
    own = _up(1.0 - _down(np.array(1.0 / N)))  # >= 1 - 1/N
    return tuple(_up(_up(X[k] * own) + _up(_up(total - X[k]) / N)) for k in range(N))


@dataclass(frozen=True)
class MonolithicBounds:
    """The network as one loop (THEORY 10.1): ``hurwitz_margin`` = -max Re eig A of the
    stacked matrix; when it is > 0, per agent and plant state the E-box bound for all
    t >= 0 from the spec's X(0) and potentials (M1) and the limsup bound (M2).

    ``certificate`` is the single-loop certificate of the stacked loop
    (:meth:`~spikecert.model.network.Network.as_closed_loop`: every check and every
    bound route of a loop, from the spec's X(0)); when it certified the spiking case,
    ``loop_limsup`` is its componentwise ultimate bound per agent and ``loop_dwell_time``
    its dwell time from t = 0 per link (channels x 2; None where it has none).
    ``link_share[k]`` (n_p x links) is each link's share of the spike part of
    ``state_limsup[k]`` (THEORY 10.11: the columns of the peak kernels times the half widths
    of its channels' boxes, summed per link; a row sums to the spike part): which link's
    thresholds to shrink first for agent k.  ``disagreement[k]`` / ``disagreement_limsup[k]``
    bound |x_p,k - x_p,mean| per plant state for all t and in the limsup (THEORY 10.6 (a):
    the rows (Pi_N (x) I) of the plant states through the same E-box; None unless every
    agent has the same number of plant states, N >= 2)."""

    hurwitz_margin: float
    state_bound: tuple[np.ndarray, ...] | None
    state_limsup: tuple[np.ndarray, ...] | None
    certificate: "Certificate | None" = None
    loop_limsup: tuple[np.ndarray, ...] | None = None
    loop_dwell_time: tuple[np.ndarray, ...] | None = None
    link_share: tuple[np.ndarray, ...] | None = None
    disagreement: tuple[np.ndarray, ...] | None = None
    disagreement_limsup: tuple[np.ndarray, ...] | None = None

    @property
    def limsup(self) -> tuple[np.ndarray, ...] | None:
        """The least of the two monolithic limsup bounds per plant state (both sound)."""
        if self.loop_limsup is None:
            return self.state_limsup
        if self.state_limsup is None:
            return self.loop_limsup
        return tuple(np.minimum(a, b) for a, b in zip(self.state_limsup, self.loop_limsup))

    def to_dict(self) -> dict:
        cert = None if self.certificate is None else self.certificate.to_dict()
        return dict(hurwitz_margin=self.hurwitz_margin, state=self.state_bound, state_limsup=self.state_limsup,
                    loop_state_limsup=self.loop_limsup, loop_dwell_time=self.loop_dwell_time,
                    link_share=self.link_share, disagreement=self.disagreement,
                    disagreement_limsup=self.disagreement_limsup, certificate=cert)


def loop_certificate(net: Network, *, tol: Tolerances = DEFAULT_TOLERANCES
                     ) -> tuple["Certificate", tuple[np.ndarray, ...] | None, tuple[np.ndarray, ...] | None]:
    """The single-loop certificate of the network as one loop (``spikecert.certify`` of
    :meth:`~spikecert.model.network.Network.as_closed_loop`, from the agents' x0), and,
    when it certified the spiking case, its componentwise ultimate bound per agent and
    its dwell time from t = 0 per link."""
    from .core import certify

    nl = net.as_closed_loop()
    x0 = np.concatenate([a.x0 for a in net.agents])
    cert = certify(nl.loop, tol=tol, initial_conditions=[x0])
    entry = next((e for e in cert.bounds if e.threshold is not None), None)
    if not cert.certified or entry is None:
        return cert, None, None
    tight = entry.tight.ebox if entry.tight is not None else None
    lim = None if tight is None else tight.x_p_componentwise_limsup
    limsup = None if lim is None else tuple(np.asarray(lim, float)[sl] for sl in nl.plant)
    dwell = entry.dwell_time_from_t0
    dwells = None if dwell is None else tuple(np.asarray(dwell, float)[sl] for sl in nl.channels)
    return cert, limsup, dwells


def monolithic_bounds(net: Network, *, tol: Tolerances = DEFAULT_TOLERANCES) -> MonolithicBounds:
    """The monolithic E-box bounds of THEORY 10.1 on every plant state, with the same
    verified kernels (``kernels.l1_parts`` on the stacked matrix, the atom of each
    channel's decoder entry), the noise by ``signals.response_bounds`` (a sinusoid's
    amplitude summed per channel: spikecert's per-channel sum, THEORY 10.4) and the
    transient by ``kernels.semigroup_bounds``.  Its cost grows like the stacked
    dimension to the fourth power or more: for small networks."""
    A, J, _ = net.stacked()
    margin = -float(np.max(np.linalg.eigvals(A).real))
    if not margin > 0:
        return MonolithicBounds(hurwitz_margin=margin, state_bound=None, state_limsup=None)
    off = net.offsets()
    n = A.shape[0]
    rows, F_cols, channels = [], [], []
    for k in range(net.n_agents):
        a, b = net.agents[k], net.block(k)
        for i in range(a.n_p):
            r = np.zeros(n)
            r[off[k] + i] = 1.0
            rows.append(r)
        F = np.zeros((n, b.F.shape[1]))
        F[off[k]:off[k + 1]] = b.F
        F_cols.append(F)
        channels += analyse_signal(a.disturbance, f"{a.name}.disturbance", tol=tol)
    R = np.array(rows)
    parts = [lk.encoder.error_box() for lk in net.links]
    lo, hi = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    F = np.hstack(F_cols)
    X0 = np.concatenate([net.initial_state(k) for k in range(net.n_agents)])
    sup, lim, pos, neg = _ebox_rows(A, J, F, R, channels, lo, hi, float(np.linalg.norm(X0)), tol)
    cuts = np.cumsum([0] + [a.n_p for a in net.agents])
    # each link's share of the limsup's spike part (THEORY 10.11): its channels' columns times their half widths
    at = np.cumsum([0] + [len(lk.rows) for lk in net.links])
    weighted = (pos + neg) * ((hi - lo) / 2)
    share = np.stack([weighted[:, at[i]:at[i + 1]].sum(axis=1) for i in range(len(net.links))], axis=1)
    dis = dis_lim = None
    sizes = {a.n_p for a in net.agents}
    if net.n_agents > 1 and len(sizes) == 1:  # THEORY 10.6 (a): the rows of x_k - x_mean, state by state
        N, n_p = net.n_agents, sizes.pop()
        R_dis = np.kron(np.eye(N) - np.full((N, N), 1.0 / N), np.eye(n_p)) @ R
        d_sup, d_lim, _, _ = _ebox_rows(A, J, F, R_dis, channels, lo, hi, float(np.linalg.norm(X0)), tol)
        dis = tuple(d_sup[cuts[k]:cuts[k + 1]] for k in range(N))
        dis_lim = tuple(d_lim[cuts[k]:cuts[k + 1]] for k in range(N))
    return MonolithicBounds(hurwitz_margin=margin,
                            state_bound=tuple(sup[cuts[k]:cuts[k + 1]] for k in range(net.n_agents)),
                            state_limsup=tuple(lim[cuts[k]:cuts[k + 1]] for k in range(net.n_agents)),
                            link_share=tuple(share[cuts[k]:cuts[k + 1]] for k in range(net.n_agents)),
                            disagreement=dis, disagreement_limsup=dis_lim)


def _ebox_rows(A: np.ndarray, J: np.ndarray, F: np.ndarray, R: np.ndarray, channels: list, lo: np.ndarray,
               hi: np.ndarray, x0: float, tol: Tolerances) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """THEORY 10.1's (M1) and (M2) on the rows R of the stacked state: the E-box bound for
    all t from |X(0)| = ``x0`` and its limsup, and the peak kernels' parts (pos, neg)."""
    pos, neg = l1_parts(A, -J, R @ A, tol=tol)
    atom = R @ -J
    pos, neg = pos + np.maximum(atom, 0), neg + np.maximum(-atom, 0)
    noise_lim, noise = response_bounds(A, F, R, channels, tol=tol)
    theta = np.zeros(R.shape[0])
    if x0 > 0:
        for i, r in enumerate(R):
            cands = semigroup_bounds(A, r[None, :], tol=tol)
            theta[i] = min((c for c, _ in cands), default=exp_bound(A, tol=tol).kappa) * x0
    sup = _up(_up(box_response(pos, neg, lo, hi) + noise) + theta)
    lim = _up((pos + neg) @ ((hi - lo) / 2) + noise_lim)
    return sup, lim, pos, neg


def monolithic_route(net: Network, *, tol: Tolerances = DEFAULT_TOLERANCES) -> MonolithicBounds:
    """The monolithic route: :func:`monolithic_bounds` on the stacked matrix and beside
    them the full single-loop certificate of the stacked loop (:func:`loop_certificate`)."""
    from dataclasses import replace

    cert, limsup, dwell = loop_certificate(net, tol=tol)
    return replace(monolithic_bounds(net, tol=tol), certificate=cert, loop_limsup=limsup, loop_dwell_time=dwell)


def _boxes(net: Network, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The error boxes [lo, hi] of agent k's received channels (links in incoming order)."""
    parts = [net.links[i].encoder.error_box() for i in net.incoming(k)]
    if not parts:
        return np.zeros(0), np.zeros(0)
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _dwell(lk, Y: np.ndarray, index: dict[tuple[int, int], int]) -> np.ndarray:
    """Each neuron's least time between spikes: Delta / Y of its signal (the target is
    0, so s* = 0; THEORY Theorem 10.1, third bullet), rounded down."""
    y = np.array([Y[index[(lk.sender, r)]] for r in lk.rows])
    d = lk.encoder.dwell_time(y, y)  # inf where the bound is 0: the neuron never fires
    return np.where(np.isinf(d), d, np.maximum(np.nextafter(d * (1 - 4 * _U), 0.0), 0.0))

