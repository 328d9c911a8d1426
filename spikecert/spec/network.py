"""Read a network spec (version 2, a ``[network]`` table) into a :class:`~spikecert.model.network.Network`.

::

    version = 2
    [[network.agents]]          # a template, repeated ``count`` times
    name = "agent"
    count = 6
    A = [[-3.5]]                # plant: A, B, C (its signal rows), F (disturbance columns)
    B = [[1.0]]
    C = [[1.0]]
    F = [[1.0]]
    x0 = [0.0]                  # initial plant state (default 0)
    per_agent = { g = [...] }   # per-agent parameters: one value per agent of the template
    controller = { D = [["g"]] }   # u = D v (static), or A, B, C, D (dynamic); v = sum of decoded links
    disturbance = { signals = ["0.3*sin(2*t + k)"] }   # k: the agent's index in its template
    noise = { bounds = [0.0] }  # sup of the measurement noise on each signal row
    [[network.links]]           # a group of links with one encoder and decoder
    topology = "ring"           # ring | path | star | all-to-all | edges
    agents = [0, 1, 2, 3, 4, 5] # the agents it spans (default: all, in order)
    signal = [0]                # the sender's rows of C that each link encodes
    encoder = { threshold = 0.05 }
    decoder = { A = [[-20.0]], B = [[20.0]], C = [[1.0]] }

Every error names the place (``network.agents[0].controller.D``), what was found and
what was expected; the file is added by the caller.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import SpecError
from ..model.encoders import IntegrateAndFire
from ..model.network import TOPOLOGIES, Agent, Network, NetworkLink, topology_edges
from .loader import _Context, _neuron_array, _required, _signal, _table, read_spec_data, spec_name_hint, spec_source
from .schema import check_network_keys

__all__ = ["is_network_spec", "load_network_data", "load_network_spec", "network_from_data"]

#: Keys that belong to a single loop and have no meaning beside [network].
_SINGLE_LOOP = ("plant", "encoder", "decoder", "links", "controller", "noise", "disturbance", "analysis",
                "simulation", "design")

MAX_AGENTS = 100_000


def is_network_spec(data: Mapping[str, Any]) -> bool:
    """Whether a parsed spec is a network spec (it has a ``[network]`` table)."""
    return isinstance(data, Mapping) and "network" in data


def load_network_spec(path: str) -> Network:
    """Read, validate and build the network spec at ``path`` (``'-'``: standard input).

    Raises
    ------
    SpecError
        For any problem with the file, located in the file and the spec.
    """
    data, _ = read_spec_data(path)
    return network_from_data(data, path)


def network_from_data(data: Mapping[str, Any], path: str) -> Network:
    """:func:`load_network_spec` on a spec already read by :func:`read_spec_data`."""
    source = spec_source(path)
    try:
        return load_network_data(data, name_hint=spec_name_hint(path))
    except SpecError as exc:
        raise exc.with_context(file=source) from None


def load_network_data(data: Mapping[str, Any], *, name_hint: str = "network") -> Network:
    """Build the :class:`Network` of a parsed network spec (its keys checked against
    ``spikecert.spec.schema.NETWORK_KEYS`` first)."""
    if not isinstance(data, Mapping):
        raise SpecError("top level is not a table", expected="a table of sections")
    if data.get("version") != 2:
        raise SpecError("is not 2", path="version", found=data.get("version"),
                        expected="version = 2 for a [network] spec")
    for key in _SINGLE_LOOP:
        if key in data:
            raise SpecError("is a single-loop table", path=key,
                            expected="a network spec describes each agent in [[network.agents]] and each link "
                                     "group in [[network.links]]")
    check_network_keys(data)
    ctx = _Context.of(data)
    if "k" in ctx.params:
        raise SpecError("is reserved in a network spec", path="parameters.k",
                        expected="another name: k is each agent's index in its template")
    net_t = _table(data, "network", required=True)
    agents = _agents(ctx, _list_of_tables(net_t, "agents", "network"))
    groups = _list_of_tables(net_t, "links", "network")
    links = []
    for g, t in enumerate(groups):
        links += _link_group(ctx, t, f"network.links[{g}]", agents)
    return Network(name=str(data.get("name", name_hint)), agents=tuple(agents), links=tuple(links))


def _list_of_tables(t: Mapping[str, Any], key: str, prefix: str) -> list[Mapping[str, Any]]:
    raw = _required(t, key, prefix)
    if not isinstance(raw, list) or not raw or not all(isinstance(x, Mapping) for x in raw):
        raise SpecError("is not a non-empty array of tables", path=f"{prefix}.{key}", found=raw,
                        expected=f"one or more [[{prefix}.{key}]] tables")
    return raw


def _count(value: Any, path: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_AGENTS:
        raise SpecError("is not a whole number in [1, 100000]", path=path, found=value)
    return value


def _agents(ctx: _Context, tables: list[Mapping[str, Any]]) -> list[Agent]:
    out: list[Agent] = []
    names: set[str] = set()
    for i, t in enumerate(tables):
        where = f"network.agents[{i}]"
        name = str(t.get("name", f"agent{i}"))
        if name in names:
            raise SpecError("is the name of another template", path=f"{where}.name", found=name,
                            expected="a name of its own")
        names.add(name)
        count = _count(t.get("count", 1), f"{where}.count")
        per_agent = _per_agent(ctx, t.get("per_agent", {}), count, f"{where}.per_agent")
        for k in range(count):
            local = _Context({**ctx.params, "k": float(k), **{p: v[k] for p, v in per_agent.items()}})
            out.append(_agent(local, t, where, name, k, count))
    return out


def _per_agent(ctx: _Context, raw: Any, count: int, path: str) -> dict[str, list[float]]:
    if not isinstance(raw, Mapping):
        raise SpecError("is not a table", path=path, found=raw, expected="name = [one value per agent]")
    out = {}
    for p, values in raw.items():
        if p in ctx.params or p == "k" or not str(p).isidentifier():
            raise SpecError("is not a free parameter name", path=f"{path}.{p}", found=p,
                            expected="an identifier other than k and the [parameters]")
        if not isinstance(values, list) or len(values) != count:
            raise SpecError(f"has {len(values) if isinstance(values, list) else 'no'} values", path=f"{path}.{p}",
                            expected=f"a list of {count} values (one per agent of the template)")
        out[p] = [ctx.number(v, f"{path}.{p}[{j}]") for j, v in enumerate(values)]
    return out


def _agent(ctx: _Context, t: Mapping[str, Any], where: str, name: str, k: int, count: int) -> Agent:
    at = f"{where}" if count == 1 else f"{where} (agent {k} of the template)"
    try:
        A = ctx.matrix(_required(t, "A", where), f"{where}.A")
        n = A.shape[0]
        B = ctx.matrix(_required(t, "B", where), f"{where}.B")
        C = ctx.matrix(_required(t, "C", where), f"{where}.C")
        F = ctx.matrix(t["F"], f"{where}.F") if "F" in t else np.zeros((n, 0))
        ct = _table(t, "controller", required=True, prefix=where)
        D = ctx.matrix(_required(ct, "D", f"{where}.controller"), f"{where}.controller.D")
        if "A" in ct:
            Ac = ctx.matrix(ct["A"], f"{where}.controller.A")
            Bc = ctx.matrix(_required(ct, "B", f"{where}.controller"), f"{where}.controller.B")
            Cc = ctx.matrix(_required(ct, "C", f"{where}.controller"), f"{where}.controller.C")
        else:
            for key in ("B", "C"):
                if key in ct:
                    raise SpecError("is given without controller.A", path=f"{where}.controller.{key}",
                                    expected="A, B, C and D for a dynamic controller, or D alone (a static gain)")
            Ac, Bc, Cc = np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0))
        disturbance = _signal(ctx, _table(t, "disturbance", prefix=where), F.shape[1], f"{where}.disturbance")
        noise_t = _table(t, "noise", prefix=where)
        noise = ctx.vector(noise_t["bounds"], f"{where}.noise.bounds", size=C.shape[0]) if "bounds" in noise_t \
            else np.zeros(C.shape[0])
        x0 = ctx.vector(t["x0"], f"{where}.x0", size=n) if "x0" in t else np.zeros(n)
        return Agent(name=where, A=A, B=B, C=C, F=F, controller=(Ac, Bc, Cc, D), disturbance=disturbance,
                     noise_bounds=noise, x0=x0, template=name, index=k)
    except SpecError as exc:
        if count == 1 or exc.path is None or not exc.path.startswith(where):
            raise
        raise SpecError(exc.message, path=at + exc.path[len(where):], found=exc.found,
                        expected=exc.expected) from None


def _link_group(ctx: _Context, t: Mapping[str, Any], where: str, agents: list[Agent]) -> list[NetworkLink]:
    kind = _required(t, "topology", where)
    if not isinstance(kind, str) or kind not in TOPOLOGIES:
        raise SpecError("is not a known topology", path=f"{where}.topology", found=kind,
                        expected=f"one of {sorted(TOPOLOGIES)}")
    N = len(agents)
    members = _indices(t.get("agents", list(range(N))), f"{where}.agents", N)
    edges: list[tuple[int, int]] | None = None
    if "edges" in t:
        if kind != "edges":
            raise SpecError(f'is given for topology = "{kind}"', path=f"{where}.edges",
                            expected='topology = "edges" for an explicit edge list')
        raw = t["edges"]
        if not isinstance(raw, list) or not all(isinstance(e, list) and len(e) == 2 for e in raw):
            raise SpecError("is not a list of [sender, receiver] pairs", path=f"{where}.edges", found=raw)
        edges = []
        for i, e in enumerate(raw):
            j, k = _indices(e, f"{where}.edges[{i}]", N)
            edges.append((j, k))
    center = t.get("center")
    if center is not None:
        if kind != "star":
            raise SpecError(f'is given for topology = "{kind}"', path=f"{where}.center",
                            expected='topology = "star"')
        center = _indices([center], f"{where}.center", N)[0]
    bidirectional = t.get("bidirectional", False)
    if not isinstance(bidirectional, bool):
        raise SpecError("is not true/false", path=f"{where}.bidirectional", found=bidirectional)
    pairs = topology_edges(kind, members, center=center, edges=edges, bidirectional=bidirectional,
                           name=f"{where}.topology")
    rows = t.get("signal", [0])
    if not isinstance(rows, list) or not rows or not all(isinstance(r, int) and not isinstance(r, bool)
                                                         for r in rows):
        raise SpecError("is not a non-empty list of row indices", path=f"{where}.signal", found=rows,
                        expected="the sender's rows of C that the link encodes, e.g. [0]")
    m = len(rows)
    enc_t = _table(t, "encoder", required=True, prefix=where)
    th = _neuron_array(ctx, _required(enc_t, "threshold", f"{where}.encoder"), m, f"{where}.encoder.threshold")
    xi = _neuron_array(ctx, enc_t.get("initial_potential", 0.0), m, f"{where}.encoder.initial_potential")
    if np.any(xi < 0) or np.any(xi > 1):
        raise SpecError("is outside [0, 1]", path=f"{where}.encoder.initial_potential",
                        expected="the initial potential as a fraction of the threshold, in [0, 1]")
    encoder = IntegrateAndFire(th, initial_potential=xi * th, name=f"{where}.encoder")
    dec_t = _table(t, "decoder", required=True, prefix=where)
    Ad = ctx.matrix(_required(dec_t, "A", f"{where}.decoder"), f"{where}.decoder.A")
    Bd = ctx.matrix(_required(dec_t, "B", f"{where}.decoder"), f"{where}.decoder.B")
    Cd = ctx.matrix(dec_t.get("C", f"eye({Ad.shape[0]})"), f"{where}.decoder.C")
    return [NetworkLink(sender=j, receiver=k, rows=tuple(rows), encoder=encoder, decoder=(Ad, Bd, Cd),
                        path=f"{where} ({j} -> {k})" if len(pairs) > 1 else where)
            for j, k in pairs]


def _indices(raw: Any, path: str, N: int) -> list[int]:
    if not isinstance(raw, list) or not all(isinstance(x, int) and not isinstance(x, bool) for x in raw):
        raise SpecError("is not a list of agent indices", path=path, found=raw,
                        expected=f"agent indices in [0, {N - 1}] (agents are numbered across the templates "
                                 "in order)")
    for x in raw:
        if not 0 <= x < N:
            raise SpecError(f"names agent {x}, which does not exist", path=path,
                            expected=f"an agent index in [0, {N - 1}]")
    return list(raw)
