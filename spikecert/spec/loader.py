"""Load and validate a spec file (TOML or JSON) into a :class:`~spikecert.model.Study`.

Every error names the file, the path inside the spec (``plant.A[1][2]``), what was
found and what was expected.  Expressions are parsed by :mod:`spikecert.expr`
(an ``ast`` whitelist); nothing in a spec is ever evaluated as code.
"""

from __future__ import annotations

import ast
import hashlib
import itertools
import json
import math
import sys
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from keyword import iskeyword
from pathlib import Path
from typing import Any

import numpy as np

from ..design import design_observer_controller
from ..errors import DesignError, SpecError
from ..expr import CONSTANTS, FUNCTIONS, Expr, parse_expr
from ..model import (
    DEFAULT_HORIZON,
    DEFAULT_WINDOW_START,
    ClosedLoop,
    Decoder,
    Link,
    LTIController,
    Nonlinearity,
    ObserverController,
    Plant,
    Signal,
    SimulationSettings,
    Study,
    absorbed_gain,
)
from ..model.encoders import (
    DEFAULT_ENCODER,
    AbstractEncoder,
    ClampedIntegrateAndFire,
    IntegrateAndFire,
    LeakyIntegrateAndFire,
    RefractoryIntegrateAndFire,
    encoder_kind,
)
from .schema import SUPPORTED_VERSIONS, check_spec_keys

__all__ = ["load_spec", "load_spec_data", "read_spec_data", "study_from_data", "is_stdin", "spec_source",
           "spec_name_hint", "STDIN", "STDIN_NAME", "SpecNumbers"]

MATRIX_FUNCTIONS = ("eye", "zeros", "ones", "diag")
MAX_INITIAL_CONDITIONS = 100_000
MAX_MATRIX_ENTRIES = 1_000_000  # eye/zeros/ones: at most 1000 x 1000 (8 MB), far above what certify can treat
RESERVED = frozenset({"t", "z"}) | frozenset(MATRIX_FUNCTIONS) | FUNCTIONS | frozenset(CONSTANTS)


STDIN = "-"  # the spec argument that reads the spec from standard input
STDIN_NAME = "<stdin>"  # how errors, certificates and reports name a spec read from it


def is_stdin(path: str | Path | None) -> bool:
    """Whether ``path`` is ``'-'``: the spec is read from standard input."""
    return path is not None and str(path) == STDIN


def spec_source(path: str | Path) -> str:
    """The name of the spec at ``path`` in errors and documents (``<stdin>`` for ``'-'``)."""
    return STDIN_NAME if is_stdin(path) else str(path)


def spec_name_hint(path: str | Path) -> str:
    """The spec's name when it gives none: the file's stem (``stdin`` for ``'-'``)."""
    return "stdin" if is_stdin(path) else Path(path).stem


def load_spec(path: str | Path) -> Study:
    """Read, validate and build the spec at ``path`` (``'-'``: from standard input,
    see :func:`read_spec_data`).

    Raises
    ------
    SpecError
        For any problem with the file, located in the file and the spec.
    """
    data, raw = read_spec_data(path)
    return study_from_data(data, raw, path)


def study_from_data(data: Mapping[str, Any], raw: bytes, path: str | Path) -> Study:
    """:func:`load_spec` on a spec already read by :func:`read_spec_data` (``spikecert
    certify`` reads a spec once and tells a network spec from a loop's by its data)."""
    source = spec_source(path)
    try:
        return load_spec_data(data, name_hint=spec_name_hint(path), source=source,
                              sha256=hashlib.sha256(raw).hexdigest())
    except SpecError as exc:
        raise exc.with_context(file=source) from None


def _read_stdin() -> bytes:
    stream = sys.stdin
    if stream is None:
        raise SpecError("cannot be read: there is no standard input", file=STDIN_NAME)
    if stream.isatty():
        raise SpecError("is a terminal", file=STDIN_NAME,
                        expected="a spec piped or redirected in (spikecert certify - < spec.toml)")
    try:
        return stream.buffer.read()
    except OSError as exc:
        raise SpecError(f"cannot be read: {exc.strerror}", file=STDIN_NAME) from None


def read_spec_data(path: str | Path) -> tuple[Mapping[str, Any], bytes]:
    """The parsed spec file at ``path`` (TOML, or JSON by its suffix) and its bytes,
    not yet validated (``spikecert design`` reads its [design] table from it).

    ``path = '-'`` reads the bytes of standard input, named ``<stdin>`` in errors: JSON
    when the first non-blank character is ``{``, TOML otherwise (a TOML document cannot
    begin with ``{``).
    """
    if is_stdin(path):
        name = STDIN_NAME
        raw = _read_stdin()
        if not raw.strip():
            raise SpecError("is empty", file=name, expected="a spec piped in (TOML, or JSON beginning with '{')")
    else:
        name = str(path)
        try:
            raw = Path(path).read_bytes()
        except OSError as exc:
            raise SpecError(f"cannot be read: {exc.strerror}", file=name) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError("is not UTF-8 text", file=name) from None
    if is_stdin(path):
        kind = "JSON" if text.lstrip().startswith("{") else "TOML"
    else:
        kind = "JSON" if Path(path).suffix.lower() == ".json" else "TOML"
    try:
        if kind == "JSON":
            data = json.loads(text)
        else:
            data = tomllib.loads(text)
    except json.JSONDecodeError as exc:
        raise SpecError(f"is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}",
                        file=name) from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"is not valid TOML: {exc}", file=name) from None
    except RecursionError:  # both parsers recurse per level of [ or {
        raise SpecError(f"is nested too deeply to be read as {kind}", file=name,
                        expected="arrays and tables nested a few levels deep") from None
    return data, raw


def load_spec_data(data: Mapping[str, Any], *, name_hint: str = "spec", source: str | None = None,
                   sha256: str | None = None) -> Study:
    """Build a :class:`Study` from an already parsed spec mapping; ``source`` and
    ``sha256`` name the file it was read from (:attr:`Study.source`, :attr:`Study.sha256`)."""
    if not isinstance(data, Mapping):
        raise SpecError("top level is not a table", expected="a table of sections")
    if "network" in data:  # spikecert.spec.network reads it; a Study is one loop
        raise SpecError("is a network spec: only `spikecert certify` and `spikecert simulate` support networks yet",
                        path="network", expected="a single-loop spec for this command (falsify, design, sweep, "
                                                 "report and check of a network are not supported yet)")
    check_spec_keys(data)  # every table, once, before anything is built
    version = data.get("version")
    if version is None:
        raise SpecError("is missing", path="version", expected=f"one of {sorted(SUPPORTED_VERSIONS)}")
    if isinstance(version, bool) or not isinstance(version, (int, float)) or version not in SUPPORTED_VERSIONS:
        raise SpecError("is not a supported spec version", path="version", found=version,
                        expected=f"one of {sorted(SUPPORTED_VERSIONS)}")
    ctx = _Context.of(data)
    plant = _plant(ctx, _table(data, "plant", required=True))
    if version == 1:
        if "links" in data:
            raise SpecError("is a version-2 table", path="links",
                            expected="version = 2 for a links table (version 1: [encoder] and [decoder])")
        sensor = _link_v1(ctx, data, plant)
        actuator = _Link("actuator", None, None, None, None)
    else:
        for key in ("encoder", "decoder"):
            if key in data:
                raise SpecError("is a version-1 table", path=key,
                                expected=f"links.sensor.{key} in a version-2 spec (the [links] table holds each "
                                         "link's encoder and decoder)")
        links_t = _table(data, "links", required=True)
        sensor = _link(ctx, _table(links_t, "sensor", prefix="links"), plant, "sensor")
        actuator = _link(ctx, _table(links_t, "actuator", prefix="links"), plant, "actuator")
        if not sensor.spiking and not actuator.spiking:
            raise SpecError("has no spiking link", path="links",
                            expected='kind = "spiking" for links.sensor, links.actuator or both: spikecert '
                                     "certifies loops with spikes in them")
    spiking = [lk for lk in (sensor, actuator) if lk.spiking]
    deltas_raw = _table(data, "analysis").get("thresholds")
    if deltas_raw is None:
        missing = [lk for lk in spiking if lk.default is None]
        if missing:
            where0 = "encoder.threshold" if version == 1 else f"links.{missing[0].name}.encoder.threshold"
            raise SpecError("no threshold given", path="analysis.thresholds",
                            expected=f"analysis.thresholds = [...] or {where0}")
        deltas_raw = [None]
        where = ["encoder.threshold" if version == 1 else "links.*.encoder.threshold"]
    else:
        if not isinstance(deltas_raw, list) or not deltas_raw:
            raise SpecError("is not a non-empty list", path="analysis.thresholds", found=deltas_raw,
                            expected="a list of thresholds (scalars or n_y x 2 arrays)")
        _refuse_two_threshold_places(data, spiking, int(version))
        where = [f"analysis.thresholds[{k}]" for k in range(len(deltas_raw))]
    noise = _signal(ctx, _table(data, "noise"), plant.n_y, "noise")
    disturbance = _signal(ctx, _table(data, "disturbance"), plant.n_d, "disturbance")
    controller = _controller(ctx, _table(data, "controller", required=True), plant, sensor.decoder,
                             sensor.kappa(), actuator=actuator.decoder, kappa_u=actuator.kappa())
    name = str(data.get("name", name_hint))
    loops = []
    # Both versions become links here: version 1's [encoder] and [decoder] are the sensor
    # link (errors keep naming those tables), with a direct link to the plant input.
    sensor_path = "" if version == 1 else "links.sensor"
    for raw, path in zip(deltas_raw, where):
        per_link = _case_thresholds(ctx, raw, path, spiking, int(version))
        links = (Link("sensor", encoder=sensor.encoder(per_link.get("sensor")), decoder=sensor.decoder,
                      path=sensor_path),
                 Link("actuator", encoder=actuator.encoder(per_link.get("actuator")), decoder=actuator.decoder))
        loops.append(ClosedLoop(plant=plant, controller=controller, noise=noise, disturbance=disturbance, name=name,
                                links=links))
    decoder = sensor.decoder
    simulation = _simulation(ctx, _table(data, "simulation"), plant, decoder, loops[0])
    resolved = dict(parameters=dict(ctx.params))
    study = Study(name=name, loops=tuple(loops), simulation=simulation, resolved=resolved, source=source,
                  sha256=sha256)
    if "design" in data:  # only `spikecert design` uses it, but no value of a spec goes unchecked
        from ..synthesis.problem import read_problem

        read_problem(data, study)
    return study


@dataclass(frozen=True)
class _Link:
    """One link as read from the spec: its encoder's ratios and initial potentials
    (None for a continuous link), its decoder (None: direct), and the default threshold
    (``encoder.threshold``, None when not given)."""

    name: str
    ratio: np.ndarray | None
    xi_frac: np.ndarray | None
    decoder: Decoder | None
    default: np.ndarray | None
    kind: type[AbstractEncoder] = IntegrateAndFire
    params: Mapping[str, Any] = field(default_factory=dict)  # the kind's own (AbstractEncoder.read_params)

    @property
    def spiking(self) -> bool:
        return self.ratio is not None

    def kappa(self) -> np.ndarray | None:
        return None if self.ratio is None else absorbed_gain(self.ratio)

    def encoder(self, th: np.ndarray | None) -> AbstractEncoder | None:
        if self.ratio is None or self.xi_frac is None:
            return None
        th = self.default if th is None else th
        assert th is not None  # the loader asks for a threshold where none is given
        return self.kind.from_spec(th, self.ratio, self.xi_frac, **self.params)


def _encoder_table(ctx: _Context, enc_t: Mapping[str, Any], n: int, prefix: str,
                   decoder: Decoder) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(amplitude ratios, initial potentials as fractions, default threshold) of an
    encoder table, checked, with the gain it puts into ``decoder`` (its ``kind``:
    :func:`_encoder_kind`)."""
    ratio = _neuron_array(ctx, enc_t.get("amplitude_ratio", 1.0), n, f"{prefix}.amplitude_ratio")
    xi_frac = _neuron_array(ctx, enc_t.get("initial_potential", 0.0), n, f"{prefix}.initial_potential")
    if np.any(ratio <= 0):
        raise SpecError("has an entry <= 0", path=f"{prefix}.amplitude_ratio", expected="positive ratios")
    if np.any(xi_frac < 0) or np.any(xi_frac > 1):
        raise SpecError("is outside [0, 1]", path=f"{prefix}.initial_potential",
                        expected="the initial potential as a fraction of the threshold, in [0, 1]")
    default = None
    if "threshold" in enc_t:  # the threshold when analysis.thresholds is not given; checked either way
        default = _neuron_array(ctx, enc_t["threshold"], n, f"{prefix}.threshold")
        if np.any(default <= 0):
            raise SpecError("has a threshold <= 0", path=f"{prefix}.threshold", found=enc_t["threshold"],
                            expected="positive thresholds")
    with np.errstate(over="ignore", invalid="ignore"):
        kappa = absorbed_gain(ratio)  # the gain absorbed into the decoder (ClosedLoop.lower)
        absorbed = decoder.B * kappa[None, :]
    if not np.all(np.isfinite(kappa)) or not np.all(np.isfinite(absorbed)):
        raise SpecError("is too large: the gain it puts into the decoder (decoder.B times the mean ratio "
                        "per channel) is not a finite number", path=f"{prefix}.amplitude_ratio",
                        found=enc_t.get("amplitude_ratio"), expected="ratios near the design rule 1")
    return ratio, xi_frac, default


def _link_v1(ctx: _Context, data: Mapping[str, Any], plant: Plant) -> _Link:
    """A version-1 spec's [encoder] and [decoder]: a spiking sensor link."""
    decoder = _decoder(ctx, _table(data, "decoder", required=True), plant)
    table = _table(data, "encoder", required=True)
    ratio, xi_frac, default = _encoder_table(ctx, table, plant.n_y, "encoder", decoder)
    kind = _encoder_kind(table, "encoder")
    return _Link("sensor", ratio, xi_frac, decoder, default, kind, kind.read_params(table, "encoder"))


def _encoder_kind(table: Mapping[str, Any], prefix: str) -> type[AbstractEncoder]:
    """The encoder class an encoder table's ``kind`` names (ENCODERS; default integrate-and-fire).
    Integrate-and-fire with ``refractory`` (or ``refractory_mode``) is the refractory kind
    of its mode, postpone or clamp (THEORY 9.1: a refractory period is a parameter of the
    integrate-and-fire neuron); with ``leak`` it is the leaky kind (THEORY 9.2), which
    refuses ``refractory`` beside it."""
    name = table.get("kind", DEFAULT_ENCODER)
    both = [k for k in ("refractory", "refractory_mode") if k in table]
    if both and ("leak" in table or name == LeakyIntegrateAndFire.kind):
        raise SpecError("is not supported yet together with leak (a leaky refractory neuron is not certified: "
                        "THEORY 9.2 and 9.1 are proved apart)", path=f"{prefix}.{both[0]}", found=table[both[0]],
                        expected="leak alone, or refractory without leak")
    if name == "iaf" and "leak" in table:
        name = LeakyIntegrateAndFire.kind
    elif name == "iaf" and ("refractory" in table or "refractory_mode" in table):
        name = RefractoryIntegrateAndFire.kind
        if table.get("refractory_mode") == ClampedIntegrateAndFire.semantics:
            name = ClampedIntegrateAndFire.kind
    kind = encoder_kind(name, path=f"{prefix}.kind")
    foreign = [k for k in table if k != "kind" and k not in kind.spec_keys]
    if foreign:  # another kind's key (e.g. leak beside kind = "iaf-refractory") would be ignored without a word
        raise SpecError(f'is not a key of the encoder kind "{kind.kind}"', path=f"{prefix}.{foreign[0]}",
                        found=table[foreign[0]], expected=", ".join(sorted(kind.spec_keys)))
    return kind


def _link(ctx: _Context, t: Mapping[str, Any], plant: Plant, name: str) -> _Link:
    """links.sensor or links.actuator of a version-2 spec (an absent link is continuous
    and direct)."""
    prefix = f"links.{name}"
    kind = t.get("kind", "continuous")
    if kind not in ("spiking", "continuous"):
        raise SpecError("is not a known link kind", path=f"{prefix}.kind", found=kind,
                        expected='"spiking" or "continuous"')
    n = plant.n_y if name == "sensor" else plant.n_u
    decoder = None
    if "decoder" in t:
        decoder = _decoder(ctx, _table(t, "decoder", prefix=prefix), plant, name=name)
    if kind == "continuous":
        if "encoder" in t:
            raise SpecError("is given for a continuous link", path=f"{prefix}.encoder",
                            expected=f'kind = "spiking" for {prefix}, or no encoder table')
        return _Link(name, None, None, decoder, None)
    if decoder is None:
        raise SpecError("is missing", path=f"{prefix}.decoder",
                        expected=f"the filter (A, B, C) that decodes the spikes of the {name} link")
    table = _table(t, "encoder", prefix=prefix)
    ratio, xi_frac, default = _encoder_table(ctx, table, n, f"{prefix}.encoder", decoder)
    kind = _encoder_kind(table, f"{prefix}.encoder")
    return _Link(name, ratio, xi_frac, decoder, default, kind, kind.read_params(table, f"{prefix}.encoder"))


def _refuse_two_threshold_places(data: Mapping[str, Any], spiking: list[_Link], version: int) -> None:
    """analysis.thresholds and an encoder's own threshold: one of them would be ignored
    without a word, so neither is chosen (the spec must say which it means)."""
    for lk in spiking:
        if lk.default is None:
            continue
        where = "encoder" if version == 1 else f"links.{lk.name}.encoder"
        table = data["encoder"] if version == 1 else data["links"][lk.name]["encoder"]
        raise SpecError("and analysis.thresholds both given: one of them would be ignored", path=f"{where}.threshold",
                        found=table["threshold"],
                        expected=f"the thresholds in one place: analysis.thresholds = [...] (every case to certify; "
                                 f"remove {where}.threshold) or {where}.threshold alone (one case; remove "
                                 "analysis.thresholds)")


def _case_thresholds(ctx: _Context, raw: Any, path: str, spiking: list[_Link], version: int) -> dict[str, np.ndarray]:
    """One entry of analysis.thresholds as each spiking link's n x 2 thresholds: a number
    (every neuron of every spiking link), an n x 2 array (the only spiking link), or a
    table ``{sensor = ..., actuator = ...}`` naming every spiking link (version 2)."""
    if raw is None:  # the links' own encoder.threshold
        return {}
    n_of = {lk.name: (lk.ratio.shape[0] if lk.ratio is not None else 0) for lk in spiking}
    if isinstance(raw, Mapping):
        if version == 1:
            raise SpecError("is a table", path=path, found=dict(raw),
                            expected="a threshold (a number or n_y x 2 numbers); per-link tables need version 2")
        names = {lk.name for lk in spiking}
        extra = set(raw) - names
        if extra or set(raw) != names:
            raise SpecError(f"names {sorted(raw)}", path=path,
                            expected=f"one entry per spiking link: {sorted(names)}")
        values = {k: _neuron_array(ctx, v, n_of[k], f"{path}.{k}") for k, v in raw.items()}
    elif len(spiking) > 1 and isinstance(raw, list):
        raise SpecError("is a list but two links spike", path=path, found=raw,
                        expected="a number (every neuron of both links) or {sensor = ..., actuator = ...}")
    else:
        values = {lk.name: _neuron_array(ctx, raw, n_of[lk.name], path) for lk in spiking}
    for k, th in values.items():
        if np.any(th <= 0):
            raise SpecError("has a threshold <= 0", path=path, found=raw, expected="positive thresholds")
    return values


# --------------------------------------------------------------------------- helpers


class _Context:
    """Resolved parameters and the expression/matrix readers that use them."""

    @classmethod
    def of(cls, data: Mapping[str, Any]) -> "_Context":
        """The readers of a parsed spec's values (its [parameters] resolved)."""
        return cls(_resolve_parameters(data.get("parameters", {})))

    def __init__(self, params: dict[str, float]) -> None:
        self.params = params

    def expr(self, value: Any, path: str, *, variables: frozenset[str] = frozenset()) -> Expr:
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise SpecError("is not a number or an expression", path=path, found=value,
                            expected="a number or an expression string")
        if isinstance(value, float) and not math.isfinite(value):
            raise SpecError("is not finite", path=path, found=value, expected="a finite number")
        names = set(self.params) | set(variables)
        expr = parse_expr(value, names=names, path=path)
        return expr.substitute(self.params)

    def number(self, value: Any, path: str) -> float:
        expr = self.expr(value, path)
        out = expr.value()
        if not math.isfinite(out):
            raise SpecError("evaluates to a non-finite number", path=path, found=value,
                            expected="a finite value")
        return float(out)

    def matrix(self, value: Any, path: str) -> np.ndarray:
        """A matrix: nested lists of numbers/expressions, or a string using
        eye(n), zeros(n, m), ones(n, m), diag(...), +, -, and scalar *."""
        if isinstance(value, str):
            return self._matrix_text(value, path)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return np.array([[self.number(value, path)]])
        if not isinstance(value, list):
            raise SpecError("is not a matrix", path=path, found=value,
                            expected="a list of rows, or eye(n)/diag(...)/zeros(n,m)")
        if all(not isinstance(r, list) for r in value):
            raise SpecError("is a flat list", path=path, found=value,
                            expected="a list of rows (use [[...], [...]]; a column is [[1], [2]])")
        rows = []
        for i, row in enumerate(value):
            if not isinstance(row, list):
                raise SpecError("is not a row", path=f"{path}[{i}]", found=row, expected="a list")
            rows.append([self.number(v, f"{path}[{i}][{j}]") for j, v in enumerate(row)])
        widths = {len(r) for r in rows}
        if len(widths) > 1:
            raise SpecError(f"has rows of lengths {sorted(widths)}", path=path,
                            expected="rows of equal length")
        return np.array(rows, dtype=float).reshape(len(rows), widths.pop() if widths else 0)

    def vector(self, value: Any, path: str, size: int | None = None) -> np.ndarray:
        """A list of numbers/expressions, or one number broadcast to ``size``."""
        if isinstance(value, list):
            vec = np.array([self.number(v, f"{path}[{i}]") for i, v in enumerate(value)])
        else:
            vec = np.full(1 if size is None else size, self.number(value, path))
        if size is not None and vec.size != size:
            raise SpecError(f"has length {vec.size}", path=path, expected=f"length {size}")
        return vec

    def _matrix_text(self, text: str, path: str) -> np.ndarray:
        if len(text) > 2000:
            raise SpecError("is too long", path=path, expected="at most 2000 characters")
        try:
            tree = ast.parse(text, mode="eval")
        except SyntaxError as exc:
            raise SpecError(f"is not a valid matrix expression: {exc.msg}", path=path, found=text,
                            expected="e.g. eye(4), -diag(1, 2), 2*zeros(2, 3)") from None
        try:
            value = self._matrix_node(tree.body, text, path)
        except RecursionError:
            raise SpecError("is nested too deeply", path=path, found=text,
                            expected="e.g. eye(4), -diag(1, 2), 2*zeros(2, 3)") from None
        return np.atleast_2d(value)

    def _matrix_node(self, node: ast.AST, text: str, path: str) -> np.ndarray | float:
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in MATRIX_FUNCTIONS:
            if node.keywords:
                raise SpecError(f"{node.func.id}() takes no keyword arguments", path=path, found=text)
            args = [self._matrix_node(a, text, path) for a in node.args]
            return _matrix_function(node.func.id, args, text, path)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            val = self._matrix_node(node.operand, text, path)
            return -val if isinstance(node.op, ast.USub) else val
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult)):
            left = self._matrix_node(node.left, text, path)
            right = self._matrix_node(node.right, text, path)
            if isinstance(node.op, ast.Mult):
                if np.ndim(left) and np.ndim(right):
                    if np.shape(left)[-1] != np.shape(right)[0]:
                        raise SpecError(f"multiplies shapes {np.shape(left)} and {np.shape(right)}", path=path,
                                        found=text, expected="inner dimensions that agree (matrix product)")
                    return np.asarray(left) @ np.asarray(right)
                return left * right
            if np.shape(left) != np.shape(right):
                raise SpecError(f"adds shapes {np.shape(left)} and {np.shape(right)}", path=path,
                                found=text, expected="operands of equal shape")
            return left + right if isinstance(node.op, ast.Add) else left - right
        if isinstance(node, (ast.List, ast.Tuple)):
            elts = [self._matrix_node(e, text, path) for e in node.elts]
            if len({np.shape(e) for e in elts}) > 1:
                raise SpecError("has rows of different lengths", path=path, found=text,
                                expected="rows of equal length, e.g. [[1, 2], [3, 4]]")
            return np.array(elts, dtype=float)
        # Any other node must be a scalar expression; parse_expr applies the whitelist.
        return self.number(ast.unparse(node), path)


def _matrix_function(name: str, args: list[np.ndarray | float], text: str, path: str) -> np.ndarray:
    def count(v: np.ndarray | float) -> int:
        if np.ndim(v) or float(v) != int(v) or int(v) < 0 or int(v) > 10_000:
            raise SpecError(f"{name}() needs whole-number sizes", path=path, found=text,
                            expected="e.g. eye(4), zeros(2, 3)")
        return int(v)

    if name == "diag":
        if len(args) == 1 and np.ndim(args[0]) == 1:
            return np.diag(np.asarray(args[0], dtype=float))
        if not args or any(np.ndim(a) for a in args):
            raise SpecError("diag() needs numbers or one list", path=path, found=text,
                            expected="diag(1, 2, 3) or diag([1, 2, 3])")
        return np.diag(np.array(args, dtype=float))
    if name == "eye":
        if len(args) != 1:
            raise SpecError("eye() takes one size", path=path, found=text, expected="eye(n)")
        shape = (count(args[0]),) * 2
    else:
        if len(args) not in (1, 2):
            raise SpecError(f"{name}() takes one or two sizes", path=path, found=text,
                            expected=f"{name}(n) or {name}(n, m)")
        shape = (count(args[0]), count(args[-1]))
    if shape[0] * shape[1] > MAX_MATRIX_ENTRIES:
        raise SpecError(f"{name}() of size {shape[0]}x{shape[1]} has {shape[0] * shape[1]} entries", path=path,
                        found=text, expected=f"at most {MAX_MATRIX_ENTRIES} entries (e.g. 1000 x 1000)")
    if name == "eye":
        return np.eye(shape[0])
    return np.zeros(shape) if name == "zeros" else np.ones(shape)


def _resolve_parameters(table: Any) -> dict[str, float]:
    """Parameters: numbers or expressions of other parameters, in any order."""
    if not isinstance(table, Mapping):
        raise SpecError("is not a table", path="parameters", found=table, expected="name = value pairs")
    exprs: dict[str, Expr] = {}
    for name, value in table.items():
        path = f"parameters.{name}"
        if not name.isidentifier() or iskeyword(name) or name.startswith("_"):
            raise SpecError("is not a valid parameter name", path=path, found=name,
                            expected="a Python identifier (not a keyword) not starting with _")
        if name in RESERVED:
            raise SpecError("is a reserved name", path=path, found=name,
                            expected=f"a name other than {sorted(RESERVED)}")
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise SpecError("is not a number or an expression", path=path, found=value,
                            expected="a number or an expression string")
        exprs[name] = parse_expr(value, names=set(table), path=path)
    resolved: dict[str, float] = {}
    pending = dict(exprs)
    while pending:
        ready = [n for n, e in pending.items() if e.free_names() <= set(resolved)]
        if not ready:
            cycle = sorted(pending)
            raise SpecError("parameters depend on each other in a cycle", path=f"parameters.{cycle[0]}",
                            found=cycle, expected="definitions that can be evaluated in some order")
        for name in ready:
            value = pending.pop(name).substitute(resolved).value()
            if not math.isfinite(value):
                raise SpecError("evaluates to a non-finite number", path=f"parameters.{name}",
                                found=table[name], expected="a finite value")
            resolved[name] = float(value)
    return resolved


def _table(data: Mapping[str, Any], key: str, *, required: bool = False, prefix: str = "") -> Mapping[str, Any]:
    value = data.get(key)
    where = f"{prefix}.{key}" if prefix else key
    if value is None:
        if required:
            raise SpecError("is missing", path=where, expected=f"a [{where}] table")
        return {}
    if not isinstance(value, Mapping):
        raise SpecError("is not a table", path=where, found=value, expected=f"a [{where}] table")
    return value


def _required(table: Mapping[str, Any], key: str, prefix: str) -> Any:
    if key not in table:
        raise SpecError("is missing", path=f"{prefix}.{key}")
    return table[key]


def _neuron_array(ctx: _Context, value: Any, n_y: int, path: str) -> np.ndarray:
    """A scalar (all neurons), a length-n_y list (both neurons of a channel), or n_y x 2."""
    if isinstance(value, list) and value and all(isinstance(v, list) for v in value):
        arr = ctx.matrix(value, path)
        if arr.shape != (n_y, 2):
            raise SpecError(f"is {arr.shape[0]}x{arr.shape[1]}", path=path,
                            expected=f"{n_y}x2 (positive, negative neuron per channel)")
        return arr
    if isinstance(value, list):
        vec = ctx.vector(value, path, size=n_y)
        return np.repeat(vec[:, None], 2, axis=1)
    return np.full((n_y, 2), ctx.number(value, path))


def _plant(ctx: _Context, t: Mapping[str, Any]) -> Plant:
    A = ctx.matrix(_required(t, "A", "plant"), "plant.A")
    n = A.shape[0]
    B = ctx.matrix(_required(t, "B", "plant"), "plant.B")
    C = ctx.matrix(_required(t, "C", "plant"), "plant.C")
    F = ctx.matrix(t["F"], "plant.F") if "F" in t else None
    y0 = ctx.vector(t["y0"], "plant.y0", size=C.shape[0]) if "y0" in t else None
    names = {}
    for key in ("states", "inputs", "outputs"):
        value = t.get(key)
        if value is not None and (not isinstance(value, list) or not all(isinstance(s, str) for s in value)):
            raise SpecError("is not a list of names", path=f"plant.{key}", found=value)
        names[key] = tuple(value) if value else None
    nl = None
    if "nonlinearity" in t:
        nt = _table(t, "nonlinearity", prefix="plant")
        phi_raw = _required(nt, "phi", "plant.nonlinearity")
        if not isinstance(phi_raw, list) or not phi_raw:
            raise SpecError("is not a non-empty list", path="plant.nonlinearity.phi", found=phi_raw,
                            expected="a list of expressions of z, one per component")
        phi = tuple(ctx.expr(p, f"plant.nonlinearity.phi[{j}]", variables=frozenset({"z"}))
                    for j, p in enumerate(phi_raw))
        m = len(phi)
        lip = ctx.vector(_required(nt, "lipschitz", "plant.nonlinearity"), "plant.nonlinearity.lipschitz", size=m)
        region = None
        if "region" in nt:
            reg = ctx.matrix(nt["region"], "plant.nonlinearity.region")
            if reg.shape != (m, 2) or np.any(reg[:, 0] >= reg[:, 1]):
                raise SpecError(f"is {reg.shape}", path="plant.nonlinearity.region",
                                expected=f"{m} rows [lo, hi] with lo < hi")
            region = tuple((float(a), float(b)) for a, b in reg)
        nl = Nonlinearity(
            offset=ctx.vector(nt.get("offset", 0.0), "plant.nonlinearity.offset", size=n),
            G=_shaped(ctx.matrix(_required(nt, "G", "plant.nonlinearity"), "plant.nonlinearity.G"),
                      (n, m), "plant.nonlinearity.G"),
            H=_shaped(ctx.matrix(_required(nt, "H", "plant.nonlinearity"), "plant.nonlinearity.H"),
                      (m, n), "plant.nonlinearity.H"),
            phi=phi, lipschitz=lip, region=region,
        )
    return Plant(A=A, B=B, C=C, F=F, y0=y0, nonlinearity=nl, state_names=names["states"],
                 input_names=names["inputs"], output_names=names["outputs"])


def _shaped(M: np.ndarray, shape: tuple[int, int], path: str) -> np.ndarray:
    if M.shape != shape:
        raise SpecError(f"is {M.shape[0]}x{M.shape[1]}", path=path, expected=f"{shape[0]}x{shape[1]}")
    return M


def _decoder(ctx: _Context, t: Mapping[str, Any], plant: Plant, name: str | None = None) -> Decoder:
    """The sensor decoder ([decoder] in version 1, links.sensor.decoder in version 2), or
    the actuator filter (links.actuator.decoder: n_g x n_u input, n_u outputs)."""
    where = "decoder" if name is None else f"links.{name}.decoder"
    A = ctx.matrix(_required(t, "A", where), f"{where}.A")
    B = ctx.matrix(_required(t, "B", where), f"{where}.B")
    C = ctx.matrix(t.get("C", f"eye({A.shape[0]})"), f"{where}.C")
    n_in, what = (plant.n_u, "n_g x n_u") if name == "actuator" else (plant.n_y, "n_f x n_y")
    if B.shape[1] != n_in:
        raise SpecError(f"is {B.shape[0]}x{B.shape[1]}", path=f"{where}.B",
                        expected=f"{A.shape[0]}x{n_in} ({what})")
    if name == "actuator" and C.shape[0] != plant.n_u:
        raise SpecError(f"is {C.shape[0]}x{C.shape[1]}", path=f"{where}.C",
                        expected=f"{plant.n_u}x{A.shape[0]} (n_u x n_g: the plant inputs)")
    return Decoder(A=A, B=B, C=C, name=where)


def _controller(ctx: _Context, t: Mapping[str, Any], plant: Plant, decoder: Decoder | None,
                kappa: np.ndarray | None, *, actuator: Decoder | None = None,
                kappa_u: np.ndarray | None = None) -> LTIController | ObserverController:
    kind = t.get("type")
    n_u = plant.n_u
    u0 = ctx.vector(t["u0"], "controller.u0", size=n_u) if "u0" in t else None
    if kind == "lti":
        for key in ("state_poles", "observer_poles", "copy_nonlinearity"):
            if key in t:
                raise SpecError("does not apply to an LTI controller", path=f"controller.{key}",
                                expected="A, B, C, D, u0")
        D = ctx.matrix(_required(t, "D", "controller"), "controller.D")
        if "A" in t:
            A = ctx.matrix(t["A"], "controller.A")
            B = ctx.matrix(_required(t, "B", "controller"), "controller.B")
            C = ctx.matrix(_required(t, "C", "controller"), "controller.C")
        else:
            A, B, C = np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0))
        return LTIController(A=A, B=B, C=C, D=D, u0=u0)
    if kind == "observer":
        for key in ("A", "B", "C", "D"):
            if key in t:
                raise SpecError("does not apply to an observer controller", path=f"controller.{key}",
                                expected="state_poles, observer_poles, u0, copy_nonlinearity")
        sp = ctx.vector(_required(t, "state_poles", "controller"), "controller.state_poles")
        op = ctx.vector(_required(t, "observer_poles", "controller"), "controller.observer_poles")
        copy = t.get("copy_nonlinearity", plant.nonlinearity is not None)
        if not isinstance(copy, bool):
            raise SpecError("is not true/false", path="controller.copy_nonlinearity", found=copy)
        try:
            with warnings.catch_warnings():
                # scipy's place_poles warns on non-convergence and numpy on overflow for extreme
                # poles: the design checks the achieved poles itself and refuses with a reason.
                warnings.simplefilter("ignore", UserWarning)
                warnings.simplefilter("ignore", RuntimeWarning)
                return design_observer_controller(plant, decoder, sp, op, u0=u0, copy_nonlinearity=copy,
                                                  kappa=kappa, actuator=actuator, kappa_u=kappa_u)
        except DesignError as exc:  # one line: the message may carry a printed array
            raise SpecError(" ".join(str(exc).split()), path="controller") from None
    raise SpecError("is not a known controller type", path="controller.type", found=kind,
                    expected='"lti" or "observer"')


def _signal(ctx: _Context, t: Mapping[str, Any], n: int, prefix: str) -> Signal:
    if not t:
        return Signal.zero(n)
    exprs: list[Expr | None] = [None] * n
    bounds: list[float | None] = [None] * n
    if "signals" in t:
        raw = t["signals"]
        if not isinstance(raw, list) or len(raw) != n:
            raise SpecError(f"has {len(raw) if isinstance(raw, list) else 'no'} entries",
                            path=f"{prefix}.signals", expected=f"a list of {n} expressions of t (one per channel)")
        for i, s in enumerate(raw):
            e = ctx.expr(s, f"{prefix}.signals[{i}]", variables=frozenset({"t"}))
            exprs[i] = None if e.is_constant() and e.value() == 0.0 else e
    if "bounds" in t:
        raw = t["bounds"]
        if not isinstance(raw, list) or len(raw) != n:
            raise SpecError(f"has {len(raw) if isinstance(raw, list) else 'no'} entries",
                            path=f"{prefix}.bounds", expected=f"a list of {n} bounds (number or \"none\")")
        for i, b in enumerate(raw):
            if b == "none":
                continue
            val = ctx.number(b, f"{prefix}.bounds[{i}]")
            if val < 0:
                raise SpecError("is negative", path=f"{prefix}.bounds[{i}]", expected="a bound >= 0")
            bounds[i] = val
    for i in range(n):
        if exprs[i] is None and bounds[i] is None:
            bounds[i] = 0.0
    return Signal(expressions=tuple(exprs), bounds=tuple(bounds))


def _grid_axis(ctx: _Context, value: Any, path: str) -> np.ndarray:
    if isinstance(value, Mapping):
        start = ctx.number(_required(value, "start", path), f"{path}.start")
        stop = ctx.number(_required(value, "stop", path), f"{path}.stop")
        num = value.get("num", 10)
        if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= 100_000:
            raise SpecError("is not a whole number in [1, 100000]", path=f"{path}.num", found=num)
        endpoint = value.get("endpoint", False)
        if not isinstance(endpoint, bool):
            raise SpecError("is not true/false", path=f"{path}.endpoint", found=endpoint)
        return np.linspace(start, stop, num, endpoint=endpoint)
    if isinstance(value, list):
        return ctx.vector(value, path)
    return np.array([ctx.number(value, path)])


def _simulation(ctx: _Context, t: Mapping[str, Any], plant: Plant, decoder: Decoder | None,
                loop: ClosedLoop) -> SimulationSettings | None:
    if not t:
        return None
    horizon = ctx.number(t.get("horizon", DEFAULT_HORIZON), "simulation.horizon")
    if horizon <= 0:
        raise SpecError("is not positive", path="simulation.horizon", found=horizon, expected="a horizon > 0")
    win = ctx.vector(t.get("window", [DEFAULT_WINDOW_START * horizon, horizon]), "simulation.window", size=2)
    if not 0 <= win[0] < win[1] <= horizon:
        raise SpecError("is not inside [0, horizon]", path="simulation.window", found=win.tolist(),
                        expected=f"[t0, t1] with 0 <= t0 < t1 <= {horizon:g}")
    n_p = plant.n_p
    if "initial_conditions" in t and "grid" in t:
        raise SpecError("both given", path="simulation.grid",
                        expected="either simulation.grid or simulation.initial_conditions")
    if "grid" in t:
        axes_raw = t["grid"]
        if not isinstance(axes_raw, list) or len(axes_raw) != n_p:
            raise SpecError("is not one entry per plant state", path="simulation.grid", found=axes_raw,
                            expected=f"a list of {n_p} values or {{start, stop, num, endpoint}} ranges")
        axes = [_grid_axis(ctx, a, f"simulation.grid[{i}]") for i, a in enumerate(axes_raw)]
        total = math.prod(len(a) for a in axes)
        if total > MAX_INITIAL_CONDITIONS:
            raise SpecError(f"has {total} initial conditions", path="simulation.grid",
                            expected=f"at most {MAX_INITIAL_CONDITIONS} (the product of the axis sizes)")
        # the product of the axes, the last varying fastest (np.meshgrid stops at 32 axes)
        ics = np.array(list(itertools.product(*axes)), dtype=float).reshape(total, n_p)
    elif "initial_conditions" in t:
        ics = ctx.matrix(t["initial_conditions"], "simulation.initial_conditions")
        if ics.shape[1] != n_p:
            raise SpecError(f"has rows of length {ics.shape[1]}", path="simulation.initial_conditions",
                            expected=f"rows of n_p = {n_p} plant states")
    else:
        ics = np.zeros((1, n_p))
    n_c = loop.lower().A_c.shape[0]
    n_f = 0 if decoder is None else decoder.n_f
    x_f0 = ctx.vector(t.get("x_f0", 0.0), "simulation.x_f0", size=n_f) if n_f else np.zeros(0)
    x_c0 = ctx.vector(t.get("x_c0", 0.0), "simulation.x_c0", size=n_c) if n_c else np.zeros(0)
    fig = ctx.vector(t["figure_x0"], "simulation.figure_x0", size=n_p) if "figure_x0" in t else None
    return SimulationSettings(horizon=horizon, window=(float(win[0]), float(win[1])),
                              initial_conditions=ics, x_f0=x_f0, x_c0=x_c0,
                              figure_initial_condition=fig)


#: The spec's number, vector and matrix readers (expressions of its parameters, never
#: evaluated as Python), for tables read outside the loader (``[design]``).
SpecNumbers = _Context
