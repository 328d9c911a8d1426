"""The simulation JSON document, typed: ``spikecert simulate --json`` read back.

:meth:`spikecert.simulate.StudyRun.to_dict` is the one producer of the document
(format :data:`~spikecert.simulate.study.SIMULATION_FORMAT`, version
:data:`~spikecert.simulate.study.SIMULATION_VERSION`); :meth:`SimulationDocument.from_dict`
is its one reader.  The report reads nothing else: a fresh run goes through
``to_dict()`` and back, exactly like a saved file, so the two cannot differ.

What the reader gives back is typed: numbers are floats (the strings ``"inf"``,
``"-inf"`` and ``"nan"`` that JSON needs become floats again), arrays are read-only
numpy arrays, and every case is its :class:`~spikecert.cases.Threshold` (None for the
continuous baseline) with its label, checked to be :func:`~spikecert.cases.case_label`
of that threshold.  A document of another format or version, a missing field or a
malformed value is a :class:`ValueError` naming it (the CLI adds the file name).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, cast, get_args

import numpy as np

from ..cases import CaseKey, Envelope, Threshold, case_key, case_label
from ..certify.result import NON_FINITE_TEXT, from_jsonable
from .study import SIMULATION_FORMAT, SIMULATION_VERSION, ValidationStatus

__all__ = ["SimulationDocument", "RunRecord", "FigureRecord", "ValidationRecord", "FigureEnvelope",
           "EnvelopeViolation", "DwellViolation", "ZenoStop"]


# --------------------------------------------------------------------------- reading JSON values


class _Fields:
    """Typed access to one JSON object; every error names the field's path in the document."""

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, Mapping):
            raise ValueError(f"{path or 'the document'} is {_found(data)}, not an object")
        self.data, self.path = data, path

    def where(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def raw(self, key: str) -> Any:
        if key not in self.data:
            raise ValueError(f"has no '{self.where(key)}'")
        return self.data[key]

    def number(self, key: str) -> float:
        return _number(self.raw(key), self.where(key))

    def number_or_none(self, key: str) -> float | None:
        value = self.raw(key)
        return None if value is None else _number(value, self.where(key))

    def integer(self, key: str) -> int:
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{self.where(key)} is {_found(value)}, not a whole number")
        return value

    def integer_or_none(self, key: str) -> int | None:
        return None if self.raw(key) is None else self.integer(key)

    def text(self, key: str) -> str:
        value = self.raw(key)
        if not isinstance(value, str):
            raise ValueError(f"{self.where(key)} is {_found(value)}, not a string")
        return value

    def text_or_none(self, key: str) -> str | None:
        return None if self.raw(key) is None else self.text(key)

    def flag(self, key: str) -> bool:
        value = self.raw(key)
        if not isinstance(value, bool):
            raise ValueError(f"{self.where(key)} is {_found(value)}, not true/false")
        return value

    def array(self, key: str, ndim: int | None = None) -> np.ndarray:
        return _array(self.raw(key), self.where(key), ndim)

    def array_or_none(self, key: str, ndim: int | None = None) -> np.ndarray | None:
        value = self.raw(key)
        return None if value is None else _array(value, self.where(key), ndim)

    def items(self, key: str) -> list[_Fields]:
        """The objects of a list field, each with its path (``runs[2]``)."""
        value = self.raw(key)
        if not isinstance(value, list):
            raise ValueError(f"{self.where(key)} is {_found(value)}, not a list")
        return [_Fields(v, f"{self.where(key)}[{k}]") for k, v in enumerate(value)]

    def child(self, key: str) -> _Fields | None:
        value = self.raw(key)
        return None if value is None else _Fields(value, self.where(key))

    def envelope(self, key: str) -> Envelope | None:
        env = self.child(key)
        if env is None:
            return None
        terms = []
        if env.data.get("terms") is not None:  # optional: the further terms of the family
            terms = [(t.number("c"), t.number("sigma"), t.number("b")) for t in env.items("terms")]
        try:
            return Envelope(c=env.number("c"), sigma=env.number("sigma"), b=env.number("b"), terms=tuple(terms))
        except ValueError as exc:
            raise ValueError(f"{env.path}: {exc}") from None

    def case(self) -> tuple[Threshold | None, str]:
        """The case of a run or figure record: its thresholds (None: the baseline) and its
        label, which must be :func:`case_label` of them."""
        value = self.raw("thresholds")  # required (null for the baseline)
        try:
            threshold = None if value is None else Threshold.from_json_fields(self.data)
        except ValueError as exc:
            raise ValueError(f"{self.where('thresholds')}: {exc}") from None
        label = self.text("case")
        if label != case_label(threshold):
            raise ValueError(f"{self.where('case')} is {label!r}, but its thresholds are {case_label(threshold)!r}")
        return threshold, label


def _found(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(value: Any, where: str) -> float:
    if isinstance(value, str) and value in NON_FINITE_TEXT:
        return float(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} is {_found(value)}, not a number")
    return float(value)



def _array(value: Any, where: str, ndim: int | None) -> np.ndarray:
    try:
        arr = np.array(from_jsonable(value), dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where} is {_found(value)}, not an array of numbers") from None
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{where} has {arr.ndim} dimension(s), not {ndim}")
    arr.setflags(write=False)
    return arr


def _options(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} is {_found(value)}, not an object")
    return {str(k): from_jsonable(v) for k, v in value.items()}


# --------------------------------------------------------------------------- the records


@dataclass(frozen=True)
class EnvelopeViolation:
    """A trajectory that left its certified envelope: at ``t``, by ``excess`` (> 0)."""

    initial_condition: int
    x_p0: tuple[float, ...]
    t: float
    excess: float


@dataclass(frozen=True)
class DwellViolation:
    """A neuron (channel, sign; from 1) that fired faster than the certified dwell time."""

    neuron: tuple[int, int]
    measured: float
    bound: float


@dataclass(frozen=True)
class ZenoStop:
    """A trajectory stopped by the Zeno guard (recorded instead of raised)."""

    initial_condition: int
    message: str


@dataclass(frozen=True)
class FigureEnvelope:
    """The envelope tested along one figure run: |X0| and the smallest margin found."""

    envelope: Envelope
    x0_norm: float
    min_margin: float

    def at(self, t: float | np.ndarray) -> float | np.ndarray:
        """The envelope's bound on |x_p(t)| for this run."""
        return self.envelope.at(t, self.x0_norm)


@dataclass(frozen=True, eq=False)
class RunRecord:
    """One case over all initial conditions (``StudyRun.to_dict()["runs"][k]``).

    ``window_max_norms`` and ``spike_rates`` have one entry per initial condition
    (a window norm is -inf for a trajectory stopped before the window);
    ``min_interspike_measured`` and ``min_interspike_bound_from_t0`` are n_y x 2 (None
    for the baseline, or when nothing was certified).
    """

    threshold: Threshold | None
    label: str
    status: ValidationStatus
    reason: str | None
    n_initial_conditions: int
    mean_spike_rate: float | None
    mean_window_max_norm: float
    worst_window_max_norm: float
    predicted_ultimate_bound: float | None
    envelope: Envelope | None
    envelope_violations: int | None
    worst_margin: float | None
    conservatism: float | None
    wall_time_s: float
    window_max_norms: np.ndarray
    spike_rates: np.ndarray
    violations: tuple[EnvelopeViolation, ...]
    stopped_by_zeno_guard: tuple[ZenoStop, ...]
    zeno_guard_rate: float | None
    min_interspike_measured: np.ndarray | None
    min_interspike_bound_from_t0: np.ndarray | None
    dwell_violations: tuple[DwellViolation, ...]

    @property
    def key(self) -> CaseKey:
        return case_key(self.threshold)

    @property
    def continuous(self) -> bool:
        return self.threshold is None

    @classmethod
    def _read(cls, f: _Fields) -> RunRecord:
        threshold, label = f.case()
        return cls(
            threshold=threshold, label=label, status=_status(f, "status"), reason=f.text_or_none("reason"),
            n_initial_conditions=f.integer("n_initial_conditions"),
            mean_spike_rate=f.number_or_none("mean_spike_rate"),
            mean_window_max_norm=f.number("mean_window_max_norm"),
            worst_window_max_norm=f.number("worst_window_max_norm"),
            predicted_ultimate_bound=f.number_or_none("predicted_ultimate_bound"),
            envelope=f.envelope("envelope"), envelope_violations=f.integer_or_none("envelope_violations"),
            worst_margin=f.number_or_none("worst_margin"), conservatism=f.number_or_none("conservatism"),
            wall_time_s=f.number("wall_time_s"), window_max_norms=f.array("window_max_norms", 1),
            spike_rates=f.array("spike_rates", 1),
            violations=tuple(EnvelopeViolation(initial_condition=v.integer("initial_condition"),
                                               x_p0=tuple(v.array("x_p0", 1).tolist()), t=v.number("t"),
                                               excess=v.number("excess")) for v in f.items("violations")),
            stopped_by_zeno_guard=tuple(ZenoStop(initial_condition=s.integer("initial_condition"),
                                                 message=s.text("message"))
                                        for s in f.items("stopped_by_zeno_guard")),
            zeno_guard_rate=f.number_or_none("zeno_guard_rate"),
            min_interspike_measured=f.array_or_none("min_interspike_measured", 2),
            min_interspike_bound_from_t0=f.array_or_none("min_interspike_bound_from_t0", 2),
            dwell_violations=tuple(_dwell_violation(v) for v in f.items("dwell_violations")),
        )


def _dwell_violation(f: _Fields) -> DwellViolation:
    neuron = f.array("neuron", 1)
    if neuron.shape != (2,):
        raise ValueError(f"{f.where('neuron')} is {neuron.tolist()}, not [channel, sign]")
    return DwellViolation(neuron=(int(neuron[0]), int(neuron[1])), measured=f.number("measured"),
                          bound=f.number("bound"))


def _status(f: _Fields, key: str) -> ValidationStatus:
    value = f.text(key)
    if value not in get_args(ValidationStatus):
        raise ValueError(f"{f.where(key)} is {value!r}, not one of {', '.join(get_args(ValidationStatus))}")
    return cast(ValidationStatus, value)


@dataclass(frozen=True, eq=False)
class FigureRecord:
    """The figure run of one case, from the spec's figure initial condition.

    ``times`` and ``x_p_norm`` are the recorded |x_p(t)|; ``spike_times[i]`` holds the
    spike times of neuron (i, +) and (i, -), at most ``spikes_truncated_at`` each, while
    ``spike_counts`` (n_y x 2) counts them all.
    """

    threshold: Threshold | None
    label: str
    x_p0: np.ndarray
    times: np.ndarray
    x_p_norm: np.ndarray
    spike_times: tuple[tuple[np.ndarray, np.ndarray], ...]
    spike_counts: np.ndarray
    spikes_truncated_at: int
    stopped: str | None
    envelope: FigureEnvelope | None

    @property
    def key(self) -> CaseKey:
        return case_key(self.threshold)

    @property
    def continuous(self) -> bool:
        return self.threshold is None

    @property
    def n_spikes(self) -> int:
        return int(self.spike_counts.sum())

    @classmethod
    def _read(cls, f: _Fields) -> FigureRecord:
        threshold, label = f.case()
        times, norm = f.array("times", 1), f.array("x_p_norm", 1)
        if times.shape != norm.shape:
            raise ValueError(f"{f.where('x_p_norm')} has {norm.size} values for {times.size} times")
        channels = f.raw("spike_times")
        if not isinstance(channels, list) or not all(isinstance(c, list) and len(c) == 2 for c in channels):
            raise ValueError(f"{f.where('spike_times')} is {_found(channels)}, not n_y pairs of lists "
                             "(positive, negative neuron)")
        spikes = tuple((_array(c[0], f"{f.where('spike_times')}[{i}][0]", 1),
                        _array(c[1], f"{f.where('spike_times')}[{i}][1]", 1)) for i, c in enumerate(channels))
        counts = f.array("spike_counts", 2)
        if counts.shape != (len(spikes), 2):
            raise ValueError(f"{f.where('spike_counts')} has shape {counts.shape}, not ({len(spikes)}, 2)")
        counts = counts.astype(np.int64)
        counts.setflags(write=False)
        env = f.child("envelope")
        tested = None
        if env is not None:
            envelope = f.envelope("envelope")
            assert envelope is not None
            tested = FigureEnvelope(envelope=envelope, x0_norm=env.number("x0_norm"),
                                    min_margin=env.number("min_margin"))
        return cls(threshold=threshold, label=label, x_p0=f.array("x_p0", 1), times=times, x_p_norm=norm,
                   spike_times=spikes, spike_counts=counts, spikes_truncated_at=f.integer("spikes_truncated_at"),
                   stopped=f.text_or_none("stopped"), envelope=tested)


@dataclass(frozen=True)
class ValidationRecord:
    """The study's validation: ``status`` (``sound`` only when every case is), the cases
    left unvalidated ``(label, reason)``, and totals over all cases."""

    status: ValidationStatus
    sound: bool
    unvalidated: tuple[tuple[str, str], ...]
    worst_margin: float | None
    envelope_violations: int
    trajectories: int

    @classmethod
    def _read(cls, f: _Fields) -> ValidationRecord:
        return cls(status=_status(f, "status"), sound=f.flag("sound"),
                   unvalidated=tuple((u.text("case"), u.text("reason")) for u in f.items("unvalidated")),
                   worst_margin=f.number_or_none("worst_margin"),
                   envelope_violations=f.integer("envelope_violations"), trajectories=f.integer("trajectories"))


@dataclass(frozen=True, eq=False)
class SimulationDocument:
    """A simulation study as ``spikecert simulate --json`` saved it (:meth:`from_dict`).

    Attributes
    ----------
    name, spec_sha256, spec_path
        The spec simulated (the certificate's sha256 and path).
    horizon, window
        Simulated horizon and metric window [s].
    command, wall_time_s, options
        The command line, its wall-clock time, and the simulator options used.
    runs
        One :class:`RunRecord` per case, in the order simulated.
    validation
        The study's validation against the certificate.
    figure
        One :class:`FigureRecord` per case.
    """

    name: str
    spec_sha256: str | None
    spec_path: str | None
    horizon: float
    window: tuple[float, float]
    command: str
    wall_time_s: float
    options: dict[str, Any]
    runs: tuple[RunRecord, ...]
    validation: ValidationRecord
    figure: tuple[FigureRecord, ...]

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimulationDocument:
        """The document read back from ``StudyRun.to_dict()`` (or its JSON file).

        Raises
        ------
        ValueError
            When ``data`` is not a simulation document of this version (``format`` and
            ``version`` say what it is), or a field is missing or malformed (named by its
            path, e.g. ``runs[1].window_max_norms``).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"is {_found(data)}, not a {SIMULATION_FORMAT!r} document")
        fmt, ver = data.get("format"), data.get("version")
        if fmt != SIMULATION_FORMAT or ver != SIMULATION_VERSION:
            raise ValueError(f"is a {fmt!r} document version {ver!r}, not {SIMULATION_FORMAT!r} "
                             f"version {SIMULATION_VERSION}")
        f = _Fields(data, "")
        window = f.array("window", 1)
        if window.shape != (2,) or not window[0] <= window[1]:
            raise ValueError(f"window is {window.tolist()}, not [start, end]")
        validation = f.child("validation")
        if validation is None:
            raise ValueError("validation is null, not an object")
        horizon = f.number("horizon")
        if not math.isfinite(horizon) or horizon <= 0:
            raise ValueError(f"horizon is {horizon}, not a positive number")
        runs = tuple(RunRecord._read(r) for r in f.items("runs"))
        return cls(name=f.text("name"), spec_sha256=f.text_or_none("spec_sha256"),
                   spec_path=f.text_or_none("spec_path"), horizon=horizon,
                   window=(float(window[0]), float(window[1])), command=f.text("command"),
                   wall_time_s=f.number("wall_time_s"), options=_options(f.raw("options"), "options"),
                   runs=runs, validation=ValidationRecord._read(validation),
                   figure=tuple(_with_family(FigureRecord._read(r), runs) for r in f.items("figure")))


def _with_family(rec: FigureRecord, runs: tuple[RunRecord, ...]) -> FigureRecord:
    """The figure record with its case's whole envelope family.

    A figure record stores the primary term (c, sigma, b) of the envelope it was tested
    against; the simulation tested the case's envelope, which its run record holds in
    full.  When the run's primary term is the figure's, the figure gets the run's family;
    otherwise it keeps the primary term alone (sound, only less tight)."""
    tested = rec.envelope
    if tested is None:
        return rec
    for run in runs:
        if run.key == rec.key and run.envelope is not None and run.envelope.as_tuple() == tested.envelope.as_tuple():
            return replace(rec, envelope=replace(tested, envelope=run.envelope))
    return rec
