"""A network of agents that talk through spiking links (THEORY section 10).

An :class:`Agent` is a plant (A, B, C, F) with a local controller (static gain D, or
dynamic A_c, B_c, C_c, D_c) whose input v is the *sum* of the decoded outputs of the
links it receives; its signal rows are the rows of C (what its links can encode), its
exogenous input the disturbance d through F, and the measurement noise on each signal
row is bounded by ``noise_bounds``.  A :class:`NetworkLink` encodes rows of its
sender's C with its own integrate-and-fire neurons (two per channel, amplitude =
threshold) and decodes them with its own filter (A_d, B_d, C_d) into the receiver's
controller input.

The block structure (THEORY 10.1): agent k's smooth state is
X_k = (x_p, x_c, z_l for every link l it receives), and with every incoming link open,

    X_k' = A_k X_k + sum_l J_l (s_l - e_l) + F_k d_k,     s_l = S_l X_j + N_l w_j,

where J_l places the link's B_d at its decoder block and S_l = the sender's C rows.
:meth:`Network.block` gives one agent's (A_k, J, S, F_k, perf rows), :meth:`Network.stacked`
the network as one matrix (every link closed continuously), for small N.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg as sla

from .._matrix import as_matrix, as_vector
from ..errors import SpecError
from .encoders import IntegrateAndFire
from .signals import Signal

if TYPE_CHECKING:  # pragma: no cover
    from .loop import ClosedLoop

__all__ = ["TOPOLOGIES", "Agent", "AgentBlock", "Network", "NetworkLink", "NetworkLoop", "as_closed_loop",
           "topology_edges"]

#: The graph shorthands of a link group, and what each means for agents 0 .. n-1 of the group.
TOPOLOGIES = {
    "ring": "agent i -> agent i+1 (mod n): each agent receives its upstream neighbour",
    "path": "agent i -> agent i+1 for i < n-1 (a chain, a platoon: agent 0 receives nothing)",
    "star": "the center -> every other agent",
    "all-to-all": "every agent -> every other agent",
    "edges": "the explicit list of [sender, receiver] pairs",
}


def topology_edges(kind: str, agents: Sequence[int], *, center: int | None = None,
                   edges: Sequence[tuple[int, int]] | None = None, bidirectional: bool = False,
                   name: str = "topology") -> list[tuple[int, int]]:
    """The (sender, receiver) pairs of a graph shorthand over ``agents`` (global indices);
    ``bidirectional`` adds each reversed edge that is not already there."""
    agents = list(agents)
    n = len(agents)
    if kind == "ring":
        if n < 2:
            raise SpecError(f"has {n} agent", path=name, expected="a ring of at least 2 agents")
        out = [(agents[i], agents[(i + 1) % n]) for i in range(n)] if n > 2 else [(agents[0], agents[1]),
                                                                                    (agents[1], agents[0])]
    elif kind == "path":
        out = [(agents[i], agents[i + 1]) for i in range(n - 1)]
    elif kind == "star":
        if center is None or center not in agents:
            raise SpecError("has no center among its agents", path=name, found=center,
                            expected=f"center = one of the agents {agents[:5]}{'...' if n > 5 else ''}")
        out = [(center, a) for a in agents if a != center]
    elif kind == "all-to-all":
        out = [(j, k) for j in agents for k in agents if j != k]
    elif kind == "edges":
        if edges is None:
            raise SpecError("is missing", path=name.rsplit(".", 1)[0] + ".edges",
                            expected='a list of [sender, receiver] pairs for topology = "edges"')
        out = [(int(j), int(k)) for j, k in edges]
    else:
        raise SpecError("is not a known topology", path=name, found=kind, expected=f"one of {sorted(TOPOLOGIES)}")
    if bidirectional:
        have = set(out)
        out += [(k, j) for j, k in out if (k, j) not in have]
    return out


@dataclass(frozen=True, eq=False)
class Agent:
    """One agent: plant, local controller, disturbance, noise on its signal rows, initial state.

    ``controller`` is (A_c, B_c, C_c, D_c) with u = C_c x_c + D_c v, x_c' = A_c x_c + B_c v,
    v the sum of the decoded outputs of the links the agent receives (n_v entries);
    a static gain has n_c = 0.  ``x0`` is the initial plant state (controller and
    decoders start at 0).  ``template`` and ``index`` say where the agent came from.
    """

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    F: np.ndarray
    controller: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    disturbance: Signal
    noise_bounds: np.ndarray
    x0: np.ndarray
    template: str = ""
    index: int = 0

    def __post_init__(self) -> None:
        w = self.name
        A = as_matrix(self.A, name=f"{w}.A", square=True)
        n = A.shape[0]
        B = as_matrix(self.B, name=f"{w}.B", shape=(n, None))
        C = as_matrix(self.C, name=f"{w}.C", shape=(None, n))
        F = as_matrix(self.F, name=f"{w}.F", shape=(n, None))
        Ac, Bc, Cc, Dc = self.controller
        Dc = as_matrix(Dc, name=f"{w}.controller.D", shape=(B.shape[1], None))
        Ac = as_matrix(Ac, name=f"{w}.controller.A", square=True)
        n_c, n_v = Ac.shape[0], Dc.shape[1]
        Bc = as_matrix(Bc, name=f"{w}.controller.B", shape=(n_c, n_v))
        Cc = as_matrix(Cc, name=f"{w}.controller.C", shape=(B.shape[1], n_c))
        if len(self.disturbance.expressions) != F.shape[1]:
            raise SpecError(f"has {len(self.disturbance.expressions)} channels", path=f"{w}.disturbance",
                            expected=f"{F.shape[1]} (one per column of {w}.F)")
        for key, value in (("A", A), ("B", B), ("C", C), ("F", F), ("controller", (Ac, Bc, Cc, Dc)),
                           ("noise_bounds", as_vector(self.noise_bounds, size=C.shape[0], name=f"{w}.noise.bounds")),
                           ("x0", as_vector(self.x0, size=n, name=f"{w}.x0"))):
            object.__setattr__(self, key, value)
        if np.any(self.noise_bounds < 0):
            raise SpecError("has a negative bound", path=f"{w}.noise.bounds", expected="bounds >= 0")

    @property
    def n_p(self) -> int:
        return self.A.shape[0]

    @property
    def n_c(self) -> int:
        return self.controller[0].shape[0]

    @property
    def n_v(self) -> int:
        """The size of the controller input (each received link's decoded output)."""
        return self.controller[3].shape[1]

    @property
    def n_s(self) -> int:
        """The number of signal rows (rows of C)."""
        return self.C.shape[0]


@dataclass(frozen=True, eq=False)
class NetworkLink:
    """A spiking link from rows ``rows`` of agent ``sender``'s C to agent ``receiver``'s
    controller input, with its own encoder (one neuron pair per row) and decoder filter
    (A_d, B_d, C_d): z' = A_d z + B_d (spike train), its output C_d z added to v."""

    sender: int
    receiver: int
    rows: tuple[int, ...]
    encoder: IntegrateAndFire
    decoder: tuple[np.ndarray, np.ndarray, np.ndarray]
    path: str = "link"

    def __post_init__(self) -> None:
        m = len(self.rows)
        Ad, Bd, Cd = self.decoder
        Ad = as_matrix(Ad, name=f"{self.path}.decoder.A", square=True)
        Bd = as_matrix(Bd, name=f"{self.path}.decoder.B", shape=(Ad.shape[0], m))
        Cd = as_matrix(Cd, name=f"{self.path}.decoder.C", shape=(None, Ad.shape[0]))
        object.__setattr__(self, "decoder", (Ad, Bd, Cd))
        object.__setattr__(self, "encoder", self.encoder.for_channels(m))
        if self.encoder.thresholds.shape[0] != m:
            raise SpecError(f"has {self.encoder.thresholds.shape[0]} channels", path=f"{self.path}.encoder",
                            expected=f"one neuron pair per encoded row ({m})")
        if not np.array_equal(self.encoder.amplitudes, self.encoder.thresholds):
            raise SpecError("has amplitudes other than the thresholds", path=f"{self.path}.encoder",
                            expected="amplitude = threshold on a network link (THEORY 10.1)")

    @property
    def name(self) -> str:
        return f"{self.sender} -> {self.receiver}"


@dataclass(frozen=True, eq=False)
class AgentBlock:
    """Agent k's local system with its incoming links open (THEORY 10.1):
    ``A`` (n_k x n_k), ``J`` the entry columns of every received channel (n_k x sum of
    their channels, links in ``incoming`` order), ``S`` its signal rows, ``F`` its
    disturbance columns, ``P`` its performance rows (the plant states)."""

    A: np.ndarray
    J: np.ndarray
    S: np.ndarray
    F: np.ndarray
    P: np.ndarray
    incoming: tuple[int, ...]

    def key(self) -> bytes:
        """Equal bytes for equal local systems (a repeated template)."""
        return b"|".join(np.ascontiguousarray(M).tobytes() + str(M.shape).encode()
                         for M in (self.A, self.J, self.S, self.F))


@dataclass(frozen=True, eq=False)
class Network:
    """Agents and the spiking links between them, validated, with the block structure."""

    name: str
    agents: tuple[Agent, ...]
    links: tuple[NetworkLink, ...]
    _incoming: tuple[tuple[int, ...], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        N = len(self.agents)
        if N == 0:
            raise SpecError("has no agents", path="network.agents", expected="at least one agent")
        if not self.links:
            raise SpecError("has no links", path="network.links",
                            expected="at least one spiking link between two agents")
        incoming: list[list[int]] = [[] for _ in range(N)]
        for i, lk in enumerate(self.links):
            for role, k in (("sender", lk.sender), ("receiver", lk.receiver)):
                if not 0 <= k < N:
                    raise SpecError(f"names agent {k}, which does not exist", path=f"{lk.path} ({role})",
                                    expected=f"an agent index in [0, {N - 1}]")
            if lk.sender == lk.receiver:
                raise SpecError(f"links agent {lk.sender} to itself", path=lk.path,
                                expected="a sender and a receiver that differ (an agent's own links are not "
                                         "supported in a network yet)")
            src, dst = self.agents[lk.sender], self.agents[lk.receiver]
            bad = [r for r in lk.rows if not 0 <= r < src.n_s]
            if bad or not lk.rows:
                raise SpecError(f"encodes row {bad[0] if bad else 'none'} of agent {lk.sender} ({src.name})",
                                path=f"{lk.path}.signal",
                                expected=f"row indices of its C in [0, {src.n_s - 1}]")
            if lk.decoder[2].shape[0] != dst.n_v:
                raise SpecError(f"has {lk.decoder[2].shape[0]} outputs", path=f"{lk.path}.decoder.C",
                                expected=f"{dst.n_v} rows: the controller input of agent {lk.receiver} "
                                         f"({dst.name}), the columns of its controller.D")
            incoming[lk.receiver].append(i)
        object.__setattr__(self, "_incoming", tuple(tuple(x) for x in incoming))

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    def incoming(self, k: int) -> tuple[int, ...]:
        """The indices of the links agent k receives."""
        return self._incoming[k]

    def n_local(self, k: int) -> int:
        a = self.agents[k]
        return a.n_p + a.n_c + sum(self.links[i].decoder[0].shape[0] for i in self._incoming[k])

    def offsets(self) -> np.ndarray:
        """Agent k's state occupies [offsets[k], offsets[k + 1]) of the stacked state."""
        return np.concatenate([[0], np.cumsum([self.n_local(k) for k in range(self.n_agents)])]).astype(int)

    def block(self, k: int) -> AgentBlock:
        """Agent k's local system, its incoming links open (module docstring)."""
        a = self.agents[k]
        Ac, Bc, Cc, Dc = a.controller
        inc = self._incoming[k]
        n_p, n_c = a.n_p, a.n_c
        n = self.n_local(k)
        A = np.zeros((n, n))
        A[:n_p, :n_p] = a.A
        A[:n_p, n_p:n_p + n_c] = a.B @ Cc
        A[n_p:n_p + n_c, n_p:n_p + n_c] = Ac
        J = np.zeros((n, sum(len(self.links[i].rows) for i in inc)))
        at, col = n_p + n_c, 0
        for i in inc:
            Ad, Bd, Cd = self.links[i].decoder
            z = slice(at, at + Ad.shape[0])
            A[z, z] = Ad
            A[:n_p, z] = a.B @ Dc @ Cd
            A[n_p:n_p + n_c, z] = Bc @ Cd
            J[z, col:col + Bd.shape[1]] = Bd
            at, col = at + Ad.shape[0], col + Bd.shape[1]
        S = np.hstack([a.C, np.zeros((a.n_s, n - n_p))])
        F = np.vstack([a.F, np.zeros((n - n_p, a.F.shape[1]))])
        P = np.hstack([np.eye(n_p), np.zeros((n_p, n - n_p))])
        return AgentBlock(A=A, J=J, S=S, F=F, P=P, incoming=inc)

    def initial_state(self, k: int) -> np.ndarray:
        """Agent k's local initial state: its x0, the controller and decoders at 0."""
        out = np.zeros(self.n_local(k))
        out[:self.agents[k].n_p] = self.agents[k].x0
        return out

    def stacked(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The network as one loop (THEORY 10.1), for small N: A = blkdiag(A_k) +
        sum_l J_l^g S_l^g, the entry columns J^g of every link channel (the spike error
        enters as -J^g e) and the rows S^g of every link channel, links in order."""
        off = self.offsets()
        n = int(off[-1])
        A = np.zeros((n, n))
        blocks = [self.block(k) for k in range(self.n_agents)]
        for k, b in enumerate(blocks):
            A[off[k]:off[k + 1], off[k]:off[k + 1]] = b.A
        n_ch = sum(len(lk.rows) for lk in self.links)
        J, S = np.zeros((n, n_ch)), np.zeros((n_ch, n))
        c = 0
        for i, lk in enumerate(self.links):
            b = blocks[lk.receiver]
            start = sum(len(self.links[j].rows) for j in b.incoming[:b.incoming.index(i)])
            m = len(lk.rows)
            J[off[lk.receiver]:off[lk.receiver + 1], c:c + m] = b.J[:, start:start + m]
            S[c:c + m, off[lk.sender]:off[lk.sender + 1]] = blocks[lk.sender].S[list(lk.rows)]
            c += m
        return A + J @ S, J, S

    def as_closed_loop(self) -> "NetworkLoop":
        """The network as one :class:`~spikecert.model.ClosedLoop`, with its block
        structure (:func:`as_closed_loop`), for small N."""
        return as_closed_loop(self)


@dataclass(frozen=True, eq=False)
class NetworkLoop:
    """The network as one :class:`~spikecert.model.ClosedLoop` (THEORY 10.1), and where
    each agent and link sits in it.

    ``plant[k]``: agent k's plant states in x_p (and its disturbance channels in d:
    ``disturbance[k]``); ``channels[i]``: link i's encoded channels in y (its neurons'
    rows of the stacked encoder, its decoder's columns); ``states``: the network's
    stacked state (:meth:`Network.stacked`) in the loop's order X = (x_p, x_f, x_c):
    X_loop = X_net[states].
    """

    loop: "ClosedLoop"
    plant: tuple[slice, ...]
    disturbance: tuple[slice, ...]
    channels: tuple[slice, ...]
    states: np.ndarray


def _slices(sizes: Sequence[int]) -> tuple[slice, ...]:
    cuts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    return tuple(slice(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:]))


def as_closed_loop(net: Network) -> NetworkLoop:
    """The network as one closed loop of the kind spikecert certifies and simulates
    (THEORY 10.1): plant blkdiag(A_k, B_k, F_k) with output y the rows every link encodes
    (links in order; a row two links encode is two outputs), one spiking sensor link of
    every link's neurons, decoder blkdiag(A_d, B_d, C_d), controller blkdiag(A_c, C_c)
    with the routing v_k = sum_{l into k} yhat_l in its B and D.

    Each channel's noise bound is its sender row's, per channel: where two links encode
    one row, the loop's noise is two independent channels (a looser set of signals than
    the network's one noise per row; the bounds stay sound)."""
    from .links import Link, stacked_encoder
    from .loop import ClosedLoop
    from .parts import Decoder, LTIController, Plant

    agents, links = net.agents, net.links
    C = np.vstack([agents[lk.sender].C[list(lk.rows)] @ _placer(net, lk.sender) for lk in links])
    plant = Plant(A=sla.block_diag(*(a.A for a in agents)), B=sla.block_diag(*(a.B for a in agents)), C=C,
                  F=sla.block_diag(*(a.F for a in agents)))
    dec = [lk.decoder for lk in links]
    decoder = Decoder(sla.block_diag(*(d[0] for d in dec)), sla.block_diag(*(d[1] for d in dec)),
                      sla.block_diag(*(d[2] for d in dec)), name=f"{net.name}.decoders")
    v_at = _slices([a.n_v for a in agents])
    yhat_at = _slices([d[2].shape[0] for d in dec])
    route = np.zeros((sum(a.n_v for a in agents), sum(d[2].shape[0] for d in dec)))
    for i, lk in enumerate(links):
        route[v_at[lk.receiver], yhat_at[i]] = np.eye(agents[lk.receiver].n_v)
    Bc = sla.block_diag(*(a.controller[1] for a in agents)) @ route
    controller = LTIController(A=sla.block_diag(*(a.controller[0] for a in agents)), B=Bc,
                               C=sla.block_diag(*(a.controller[2] for a in agents)),
                               D=sla.block_diag(*(a.controller[3] for a in agents)) @ route)
    noise = Signal(expressions=(None,) * C.shape[0],
                   bounds=tuple(float(agents[lk.sender].noise_bounds[r]) for lk in links for r in lk.rows))
    dist = [a.disturbance for a in agents]
    disturbance = Signal(expressions=sum((d.expressions for d in dist), ()), bounds=sum((d.bounds for d in dist), ()))
    encoder = stacked_encoder(tuple(lk.encoder for lk in links))
    loop = ClosedLoop(plant=plant, controller=controller, noise=noise, disturbance=disturbance, name=net.name,
                      links=(Link("sensor", encoder=encoder, decoder=decoder, path="network.links"),))
    # the network's X_k = (x_p, x_c, z of each incoming link) -> the loop's (x_p, z of each link, x_c)
    off = net.offsets()
    p_idx: list[int] = []
    c_idx: list[int] = []
    z_idx: list[list[int]] = [[] for _ in links]
    for k, a in enumerate(agents):
        at = int(off[k])
        p_idx += range(at, at + a.n_p)
        c_idx += range(at + a.n_p, at + a.n_p + a.n_c)
        at += a.n_p + a.n_c
        for i in net.incoming(k):
            n_z = links[i].decoder[0].shape[0]
            z_idx[i] = list(range(at, at + n_z))
            at += n_z
    states = np.array(p_idx + [j for z in z_idx for j in z] + c_idx, dtype=np.intp)
    return NetworkLoop(loop=loop, plant=_slices([a.n_p for a in agents]),
                       disturbance=_slices([a.F.shape[1] for a in agents]),
                       channels=_slices([len(lk.rows) for lk in links]), states=states)


def _placer(net: Network, k: int) -> np.ndarray:
    """The n_p(k) x (sum of every agent's n_p) matrix that picks agent k's plant state."""
    sizes = [a.n_p for a in net.agents]
    at = sum(sizes[:k])
    out = np.zeros((sizes[k], sum(sizes)))
    out[:, at:at + sizes[k]] = np.eye(sizes[k])
    return out
