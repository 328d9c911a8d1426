"""The design problem of a spec's ``[design]`` table (``spikecert design``, issue 11).

A design problem is a precision target on the plant state, an objective (spikes per
second, certified or measured) and the freedom the designer has: the encoder
thresholds (always), the decoder poles and the controller's pole scales (optionally),
each with bounds.  Every value is read with the spec's own readers (numbers or
expressions of its ``[parameters]``, never ``eval``), and every error names its place
in the table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from ..errors import SpecError
from ..model import AbstractEncoder, ClosedLoop, Decoder, Study
from ..model.links import BEYOND_SEED
from ..spec.loader import SpecNumbers

__all__ = ["Target", "ThresholdFreedom", "StructureFreedom", "DesignProblem", "read_problem",
           "OBJECTIVES", "SHARES", "DEFAULT_BUDGET", "DEFAULT_FRONT"]

OBJECTIVES = ("certified_rate", "measured_rate")
SHARES = ("uniform", "channel", "neuron")
#: Structure candidates scored when neither the table nor ``--budget`` says.
DEFAULT_BUDGET = 40
#: Points of the Pareto front (targets from a tenth to ten times the target).
DEFAULT_FRONT = 9
#: Most points of a Pareto front (each is an allocation and, with --simulate, a simulation).
MAX_FRONT = 50
#: Default threshold range (absolute units of y).
DEFAULT_THRESHOLD_RANGE = (1e-6, 10.0)

Objective = Literal["certified_rate", "measured_rate"]
Share = Literal["uniform", "channel", "neuron"]


@dataclass(frozen=True)
class Target:
    """What the designed loop must certify.

    ``ultimate_bound``: limsup |x_p| (2-norm); ``components``: limsup |x_p,k| per plant
    state (inf = free); ``outputs``: limsup |C_p,i x_p| per output; ``transient``:
    (T, B): the certified envelope at t = T from the spec's largest initial deviation is
    at most B.  At least one of them is given.
    """

    ultimate_bound: float | None = None
    components: np.ndarray | None = None
    outputs: np.ndarray | None = None
    transient: tuple[float, float] | None = None

    def scaled(self, factor: float) -> Target:
        """Every bound of the target times ``factor`` (the Pareto front's targets)."""
        return Target(
            ultimate_bound=None if self.ultimate_bound is None else self.ultimate_bound * factor,
            components=None if self.components is None else self.components * factor,
            outputs=None if self.outputs is None else self.outputs * factor,
            transient=None if self.transient is None else (self.transient[0], self.transient[1] * factor))

    @property
    def primary(self) -> float:
        """The number a front is drawn against: the ultimate bound, else the first finite
        component or output bound, else the transient bound."""
        if self.ultimate_bound is not None:
            return self.ultimate_bound
        for vec in (self.components, self.outputs):
            if vec is not None and np.any(np.isfinite(vec)):
                return float(np.min(vec[np.isfinite(vec)]))
        assert self.transient is not None
        return self.transient[1]

    def text(self) -> str:
        parts = []
        if self.ultimate_bound is not None:
            parts.append(f"limsup |x_p| <= {self.ultimate_bound:.4g}")
        if self.components is not None:
            parts.append("limsup |x_p,k| <= [" + ", ".join(f"{v:.4g}" for v in self.components) + "]")
        if self.outputs is not None:
            parts.append("limsup |C_p,i x_p| <= [" + ", ".join(f"{v:.4g}" for v in self.outputs) + "]")
        if self.transient is not None:
            parts.append(f"|x_p({self.transient[0]:g})| <= {self.transient[1]:.4g}")
        return ", ".join(parts)

    def to_dict(self) -> dict:
        return dict(ultimate_bound=self.ultimate_bound,
                    components=None if self.components is None else self.components.tolist(),
                    outputs=None if self.outputs is None else self.outputs.tolist(),
                    transient=None if self.transient is None else dict(time=self.transient[0],
                                                                        bound=self.transient[1]))


@dataclass(frozen=True)
class ThresholdFreedom:
    """How the thresholds may be chosen: one for every neuron (``uniform``), one per
    output channel (both neurons of it), or one per neuron; each in [lo, hi]."""

    share: Share = "neuron"
    lo: float = DEFAULT_THRESHOLD_RANGE[0]
    hi: float = DEFAULT_THRESHOLD_RANGE[1]

    def groups(self, n_y: int) -> np.ndarray:
        """The 0/1 matrix (2 n_y neurons x variables) taking the free thresholds to the
        neurons (row 2 i + l is neuron (i, l))."""
        n = 2 * n_y
        if self.share == "uniform":
            return np.ones((n, 1))
        if self.share == "channel":
            return np.kron(np.eye(n_y), np.ones((2, 1)))
        return np.eye(n)


@dataclass(frozen=True)
class StructureFreedom:
    """The decoder and controller freedom: ``decoder_poles`` (n_f x 2, |pole| range of
    each state of a diagonal decoder A_f = -diag(p), B_f keeping its sign per channel),
    ``state_scale`` and ``observer_scale`` (range of a factor on the spec's observer
    controller's state and observer poles).  None: fixed as in the spec."""

    decoder_poles: np.ndarray | None = None
    state_scale: tuple[float, float] | None = None
    observer_scale: tuple[float, float] | None = None

    @property
    def free(self) -> bool:
        return self.decoder_poles is not None or self.state_scale is not None or self.observer_scale is not None

    def bounds(self) -> np.ndarray:
        """The search box, in log units: one row (lo, hi) per free variable (decoder poles,
        then the state scale, then the observer scale)."""
        rows = []
        if self.decoder_poles is not None:
            rows += [(math.log(lo), math.log(hi)) for lo, hi in self.decoder_poles]
        for rng in (self.state_scale, self.observer_scale):
            if rng is not None:
                rows.append((math.log(rng[0]), math.log(rng[1])))
        return np.array(rows, dtype=float).reshape(len(rows), 2)

    def names(self) -> list[str]:
        out = []
        if self.decoder_poles is not None:
            out += [f"decoder pole {k + 1}" for k in range(len(self.decoder_poles))]
        if self.state_scale is not None:
            out.append("state pole scale")
        if self.observer_scale is not None:
            out.append("observer pole scale")
        return out


@dataclass(frozen=True)
class DesignProblem:
    """A spec's ``[design]`` table, read and checked (:func:`read_problem`)."""

    target: Target
    objective: Objective
    weights: np.ndarray  # per output channel: a spike of channel i counts weights[i]
    thresholds: ThresholdFreedom
    structure: StructureFreedom
    budget: int
    front: int

    def with_budget(self, budget: int | None) -> DesignProblem:
        return self if budget is None else replace(self, budget=int(budget))

    def neuron_weights(self) -> np.ndarray:
        """The objective's weight of each neuron (2 n_y, row-major as the thresholds)."""
        return np.repeat(self.weights, 2)


def _positive(nums: SpecNumbers, value: Any, path: str, *, allow_inf: bool = False) -> float:
    if allow_inf and ((isinstance(value, float) and math.isinf(value) and value > 0) or value == "inf"):
        return math.inf  # TOML's inf, or the string "inf" (JSON has no infinity)
    out = nums.number(value, path)
    if not out > 0:
        raise SpecError("must be positive", path=path, found=value,
                        expected="a positive number" + (" (or inf: free)" if allow_inf else ""))
    return out


def _range(nums: SpecNumbers, value: Any, path: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise SpecError("is not a [min, max] pair", path=path, found=value, expected="[min, max], 0 < min <= max")
    lo, hi = (_positive(nums, v, f"{path}[{k}]") for k, v in enumerate(value))
    if lo > hi:
        raise SpecError("has min > max", path=path, found=value, expected="[min, max], 0 < min <= max")
    return lo, hi


def _table(t: Mapping[str, Any], key: str, prefix: str) -> Mapping[str, Any]:
    value = t.get(key, {})
    if not isinstance(value, Mapping):
        raise SpecError("is not a table", path=f"{prefix}.{key}", found=value, expected=f"a [{prefix}.{key}] table")
    return value


def _per(nums: SpecNumbers, value: Any, path: str, size: int, what: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != size:
        raise SpecError(f"is not a list of {size} bounds", path=path, found=value,
                        expected=f"one positive bound (or inf) per {what}")
    vec = np.array([_positive(nums, v, f"{path}[{k}]", allow_inf=True) for k, v in enumerate(value)])
    if not np.any(np.isfinite(vec)):
        raise SpecError("bounds nothing (every entry is inf)", path=path, expected="at least one finite bound")
    return vec


def sensor_decoder(loop: ClosedLoop) -> Decoder:
    """The sensor decoder of a loop ``spikecert design`` works on (a spiking sensor link
    alone; :func:`read_problem` refuses any other)."""
    assert loop.decoder is not None  # read_problem refuses a loop without one
    return loop.decoder


def sensor_encoder(loop: ClosedLoop) -> AbstractEncoder:
    """The sensor encoder of a loop ``spikecert design`` works on."""
    assert loop.encoder is not None  # read_problem refuses a loop without one
    return loop.encoder


def read_problem(data: Mapping[str, Any], study: Study) -> DesignProblem:
    """The design problem of the parsed spec ``data`` (already loaded as ``study``).

    Raises
    ------
    SpecError
        With the place in the ``[design]`` table and what was expected.
    """
    t = data.get("design")
    if not study.loops[0].lower().seed_structure:
        into_plant = study.loops[0].link_into("u").name
        raise SpecError(f"is given for a loop with {BEYOND_SEED}", path="design",
                        expected="a loop with a spiking sensor link alone (the seed's structure, THEORY 1-6): "
                                 f"spikecert design does not design {into_plant} links yet")
    if t is None:
        raise SpecError("is missing", path="design",
                        expected="a [design] table with a [design.target] (see docs/design.md)")
    if not isinstance(t, Mapping):
        raise SpecError("is not a table", path="design", found=t, expected="a [design] table")
    nums = SpecNumbers.of(data)
    loop = study.loops[0]
    n_p, n_y = loop.plant.n_p, loop.plant.n_y
    target = _target(nums, _table(t, "target", "design"), n_p, n_y, study)
    objective = t.get("objective", "certified_rate")
    if objective not in OBJECTIVES:
        raise SpecError("is not a known objective", path="design.objective", found=objective,
                        expected=" or ".join(repr(o) for o in OBJECTIVES))
    if objective == "measured_rate" and study.simulation is None:
        raise SpecError("needs a [simulation] table to measure spike rates", path="design.objective",
                        found=objective, expected='"certified_rate", or a [simulation] table')
    weights = np.ones(n_y)
    if "weights" in t:
        weights = nums.vector(t["weights"], "design.weights", size=n_y)
        if np.any(weights < 0) or not np.any(weights > 0):
            raise SpecError("must be >= 0 with at least one > 0", path="design.weights", found=t["weights"],
                            expected=f"{n_y} weights, one per output channel")
    budget = _count(t, "budget", DEFAULT_BUDGET, 1)
    front = _count(t, "front", DEFAULT_FRONT, 2, most=MAX_FRONT)
    th_t = _table(t, "thresholds", "design")
    share = th_t.get("share", "neuron")
    if share not in SHARES:
        raise SpecError("is not a known sharing", path="design.thresholds.share", found=share,
                        expected=" or ".join(repr(s) for s in SHARES))
    lo = _positive(nums, th_t.get("min", DEFAULT_THRESHOLD_RANGE[0]), "design.thresholds.min")
    hi = _positive(nums, th_t.get("max", DEFAULT_THRESHOLD_RANGE[1]), "design.thresholds.max")
    if lo >= hi:
        raise SpecError("is not above design.thresholds.min", path="design.thresholds.max", found=hi,
                        expected=f"a maximum > {lo:g}")
    structure = _structure(nums, t, data, study)
    return DesignProblem(target=target, objective=objective, weights=weights,
                         thresholds=ThresholdFreedom(share=share, lo=lo, hi=hi), structure=structure,
                         budget=budget, front=front)


def _count(t: Mapping[str, Any], key: str, default: int, least: int, most: int | None = None) -> int:
    value = t.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < least or (most is not None and value > most):
        raise SpecError(f"is not an integer >= {least}" + ("" if most is None else f" and <= {most}"),
                        path=f"design.{key}", found=value)
    return value


def _target(nums: SpecNumbers, t: Mapping[str, Any], n_p: int, n_y: int, study: Study) -> Target:
    if not t:
        raise SpecError("is missing or empty", path="design.target",
                        expected="ultimate_bound, components, outputs and/or transient")
    ult = None if "ultimate_bound" not in t else _positive(nums, t["ultimate_bound"], "design.target.ultimate_bound")
    comps = None if "components" not in t else _per(nums, t["components"], "design.target.components", n_p,
                                                     "plant state")
    outs = None if "outputs" not in t else _per(nums, t["outputs"], "design.target.outputs", n_y, "output")
    transient = None
    if "transient" in t:
        tr = t["transient"]
        if not isinstance(tr, Mapping) or set(tr) != {"time", "bound"}:
            raise SpecError("is not a {time, bound} table", path="design.target.transient", found=tr,
                            expected="transient = { time = T, bound = B }")
        if study.simulation is None:
            raise SpecError("needs the spec's initial conditions ([simulation] grid)",
                            path="design.target.transient", expected="a [simulation] table")
        transient = (nums.number(tr["time"], "design.target.transient.time"),
                     _positive(nums, tr["bound"], "design.target.transient.bound"))
        if not transient[0] >= 0:
            raise SpecError("must be >= 0", path="design.target.transient.time", found=tr["time"])
    if ult is None and comps is None and outs is None:
        raise SpecError("has no ultimate-bound target", path="design.target",
                        expected="ultimate_bound, components or outputs (transient is an extra requirement)")
    return Target(ultimate_bound=ult, components=comps, outputs=outs, transient=transient)


def _structure(nums: SpecNumbers, t: Mapping[str, Any], data: Mapping[str, Any], study: Study) -> StructureFreedom:
    dec_t = _table(t, "decoder", "design")
    ctl_t = _table(t, "controller", "design")
    poles = None
    if "poles" in dec_t:
        loop = study.loops[0]
        dec = sensor_decoder(loop)
        A_f, B_f, n_f = dec.A, dec.B, dec.n_f
        raw = dec_t["poles"]
        if not isinstance(raw, list) or len(raw) != n_f:
            raise SpecError(f"is not a list of {n_f} ranges", path="design.decoder.poles", found=raw,
                            expected="one [min, max] range of |pole| per decoder state")
        poles = np.array([_range(nums, r, f"design.decoder.poles[{k}]") for k, r in enumerate(raw)])
        diagonal = np.allclose(A_f, np.diag(np.diag(A_f)), rtol=0, atol=0) and n_f == loop.plant.n_y \
            and np.allclose(np.abs(B_f), np.abs(np.diag(np.diag(A_f))), rtol=0, atol=0) \
            and np.allclose(dec.C, np.eye(n_f), rtol=0, atol=0)
        if not diagonal:
            raise SpecError("applies to a diagonal decoder only", path="design.decoder.poles",
                            expected="decoder A = -diag(p), B = +-diag(p), C = eye(n_y) in the spec")
    scales: list[tuple[float, float] | None] = []
    for key in ("state_pole_scale", "observer_pole_scale"):
        if key not in ctl_t:
            scales.append(None)
            continue
        ctl = data.get("controller", {})
        if not isinstance(ctl, Mapping) or ctl.get("type") != "observer":
            raise SpecError("applies to an observer controller only", path=f"design.controller.{key}",
                            expected='controller.type = "observer" with state_poles and observer_poles')
        scales.append(_range(nums, ctl_t[key], f"design.controller.{key}"))
    return StructureFreedom(decoder_poles=poles, state_scale=scales[0], observer_scale=scales[1])
