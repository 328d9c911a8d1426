"""Running a sweep: one task per (grid point, chunk of initial conditions), on any
:class:`concurrent.futures.Executor`.

A task loads its point (the parameter values replaced in the parsed spec before it is
built, so every expression using them is evaluated again), certifies it and, when asked,
simulates its chunk of initial conditions against the certificate.  It returns small
picklable summaries (:class:`~spikecert.sweep.results.TaskResult`: floats and strings,
never trajectories); the rows are assembled from them in (point, case) order, so the
table does not depend on where or in which order the tasks ran: a process pool and a
Dask cluster give the same floats bit for bit.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._warnings import quiet_float_warnings
from ..errors import SpecError, SpikecertError
from .grid import DELTA, ICS, Axis, axes_from_grid, check_axes, points
from .results import CaseChunk, TaskResult, assemble, metadata_of

__all__ = ["Task", "SweepPlan", "plan", "run_task", "run_plan", "sweep", "warm_worker"]

_WARM = False  # this process has compiled (or loaded) the numba kernels


def warm_worker(simulate: bool = True) -> None:
    """Compile the simulator's kernels once per process (a worker initializer; also
    called by every simulating task, so a Dask worker warms itself on its first task)."""
    global _WARM
    if simulate and not _WARM:
        from ..simulate import warmup

        warmup()
        _WARM = True


@dataclass(frozen=True)
class Task:
    """One unit of work: the point (its index and axis values), what to build it from
    (the parsed spec, or a loaded study for a loop built in Python), and the chunk
    ``[ic_start, ic_stop)`` of its initial conditions to simulate (None: certify only)."""

    point: int
    values: tuple[tuple[str, float], ...]
    axes: tuple[Axis, ...]
    data: Mapping[str, Any] | None
    study: Any  # the Study itself when data is None (a loop built in Python)
    spiking: tuple[str, ...]
    name_hint: str
    source: str | None
    sha256: str | None
    simulate: bool
    horizon: float | None
    max_ics: int | None
    max_work: float | None = None  # SimulationOptions.max_work (None: its default)
    chunk: int = 0
    ic_range: tuple[int, int] | None = None


def _link_threshold(data: Mapping[str, Any], link: str) -> Any:
    """``links.<link>.encoder.threshold`` of a version-2 spec (None when not given)."""
    links = data.get("links")
    if not isinstance(links, Mapping):
        return None
    encoder = (links.get(link) or {}).get("encoder") if isinstance(links.get(link), Mapping) else None
    return encoder.get("threshold") if isinstance(encoder, Mapping) else None


def point_data(data: Mapping[str, Any], axes: Sequence[Axis], values: Mapping[str, float],
               spiking: Sequence[str]) -> dict[str, Any]:
    """The parsed spec of one point: each parameter axis's value in ``[parameters]``,
    the threshold axes in ``analysis.thresholds`` (and no ``encoder.threshold`` left, which
    would be a second place): one entry, a number, for ``delta``;
    for per-link axes of a loop where both links spike, ``{<link> = ..., ...}`` per link name
    with the other link's threshold taken from each of the spec's entries in turn (one
    case per distinct entry), else from its ``encoder.threshold``.

    Raises
    ------
    SpecError
        When a link is swept alone and the spec gives the other link no threshold.
    """
    out = copy.deepcopy(dict(data))
    links: dict[str, Any] = {}
    for axis in axes:
        value = values[axis.name]
        if axis.kind == "parameter":
            out["parameters"] = {**out["parameters"], axis.name: value}
        elif axis.kind == "delta" and axis.link is None:
            links = {DELTA: value}
        elif axis.kind == "delta":
            links[str(axis.link)] = value
    if not links:
        return out
    if DELTA in links or len(spiking) == 1:
        entries: list[Any] = [next(iter(links.values()))]
    else:
        swept = next(iter(links))
        others = [link for link in spiking if link not in links]
        raw = (data.get("analysis") or {}).get("thresholds") if isinstance(data.get("analysis"), Mapping) else None
        given = raw if isinstance(raw, list) and raw else [None]
        entries = []
        for entry in given:
            table = dict(links)
            for link in others:
                if isinstance(entry, Mapping) and link in entry:
                    table[link] = entry[link]
                elif entry is not None and not isinstance(entry, (Mapping, list)):
                    table[link] = entry  # a number: every neuron of both links
                else:
                    table[link] = _link_threshold(data, link)
                if table[link] is None:
                    raise SpecError(f"sweeps delta.{swept} but the spec gives the {link} link no threshold",
                                    path="--grid", expected=f"a delta.{link} axis too, or analysis.thresholds "
                                                            f"or links.{link}.encoder.threshold in the spec")
            if table not in entries:
                entries.append({link: table[link] for link in spiking})
    out["analysis"] = {**(out.get("analysis") or {}), "thresholds": entries}
    _drop_encoder_thresholds(out)  # the point's thresholds are all in analysis.thresholds now
    return out


def _drop_encoder_thresholds(data: dict[str, Any]) -> None:
    """Remove ``encoder.threshold`` and every ``links.*.encoder.threshold`` from the (copied)
    spec data: the loader refuses a threshold given there and in analysis.thresholds."""
    tables = [data.get("encoder")]
    links = data.get("links")
    if isinstance(links, Mapping):
        tables += [lk.get("encoder") for lk in links.values() if isinstance(lk, Mapping)]
    for table in tables:
        if isinstance(table, dict):
            table.pop("threshold", None)


def _load(task: Task) -> Any:
    """The study of ``task``'s point."""
    values = dict(task.values)
    if task.data is None:
        study = task.study
        if DELTA in values:
            study = study.with_thresholds([values[DELTA]])
        return study
    from ..spec import load_spec_data

    digest = hashlib.sha256((task.sha256 or "").encode() + json.dumps(sorted(values.items())).encode())
    try:
        return load_spec_data(point_data(task.data, task.axes, values, task.spiking), name_hint=task.name_hint,
                              source=task.source, sha256=digest.hexdigest())
    except SpecError as exc:
        raise exc.with_context(file=task.source) if task.source else exc from None


def _spiking(study: Any) -> list[str]:
    return [lk.name for lk in study.loops[0].spiking]


def _ics(study: Any, n: int | None) -> Any:
    """The initial conditions simulated: the first ``n`` evenly subsampled, as
    :func:`~spikecert.simulate.run_study` (``max_ics``) does."""
    import numpy as np

    ics = study.simulation.initial_conditions
    if n is not None and len(ics) > n:
        ics = ics[np.linspace(0, len(ics) - 1, n).round().astype(int)]
    return ics


def _max_ics(task: Task) -> int | None:
    values = dict(task.values)
    return int(values[ICS]) if ICS in values else task.max_ics


def run_task(task: Task) -> TaskResult:
    """Load, certify and (for a chunk) simulate one task; a deliberate error of
    spikecert (a point that does not load, a solver or simulation failure) is the
    result's ``error``, never raised."""
    try:
        with quiet_float_warnings():  # as the CLI does (spikecert.cli.main)
            warm_worker(task.simulate)
            return _run(task)
    except SpikecertError as exc:
        return TaskResult(point=task.point, chunk=task.chunk, error=f"{type(exc).__name__}: {exc}")


def _run(task: Task) -> TaskResult:
    import numpy as np

    from ..certify import certify
    from ..frames import delta_of, extreme, real

    study = _load(task)
    cert = certify(study)
    failed = ",".join(c.id for c in cert.failed())
    cases = []
    for case in study.cases:
        bound = cert.bound(case)
        env = bound.envelope
        cases.append(dict(
            case=case.label, continuous=case.continuous, delta=delta_of(case.threshold), verdict=cert.verdict,
            certified=bool(cert.certified), bounds_certified=bool(cert.bounds_certified), failed_checks=failed,
            ultimate_bound=real(bound.ultimate_bound_xp), envelope_c=real(None if env is None else env.c),
            envelope_sigma=real(None if env is None else env.sigma), envelope_b=real(None if env is None else env.b),
            dwell_time=extreme(bound.min_interspike_time, np.min)))
    chunks: list[CaseChunk] = []
    if task.ic_range is not None:
        chunks = _simulate(task, study, cert)
    return TaskResult(point=task.point, chunk=task.chunk, cases=tuple(cases), chunks=tuple(chunks),
                      n_ics=len(_ics(study, _max_ics(task))) if task.simulate else 0)


def _simulate(task: Task, study: Any, cert: Any) -> list[CaseChunk]:
    import numpy as np

    from ..model import metric_window
    from ..simulate.cases import certified_dwell_time
    from ..simulate.study import run_case

    sim = study.simulation
    T = sim.horizon if task.horizon is None else float(task.horizon)
    window = metric_window(sim, T)  # the window simulate --horizon T measures
    assert task.ic_range is not None
    start, stop = task.ic_range
    ics = _ics(study, _max_ics(task))[start:stop]
    out = []
    for case in study.cases:
        bound = cert.bound(case)
        run, _opts, _on_zeno = run_case(case, bound, ics, sim.x_f0, sim.x_c0, T, window,
                                        options=_options(task.max_work), workers=1)
        b = run.batch
        dwell = certified_dwell_time(bound) if not case.continuous else None
        out.append(CaseChunk(
            window_max_norms=tuple(float(v) for v in b.window_max_norms),
            spike_rates=tuple(float(v) for v in b.spike_rates), completed=tuple(bool(v) for v in b.completed),
            envelope_margins=None if b.envelope_margins is None else tuple(float(v) for v in b.envelope_margins),
            resolution=float(b.resolution), stops=len(b.stops),
            min_interspike=None if run.min_interspike_measured is None
            else tuple(float(v) for v in np.ravel(run.min_interspike_measured)),
            dwell_bound=None if dwell is None else tuple(float(v) for v in np.ravel(np.broadcast_to(
                dwell, np.shape(b.min_interspike_measured)))),
            reason=run.reason))
    return out


def _options(max_work: float | None) -> Any:
    """The SimulationOptions of a sweep's simulations: the defaults, with ``max_work`` when given."""
    from ..simulate import SimulationOptions

    return SimulationOptions() if max_work is None else SimulationOptions(max_work=max_work)


def _check_work(study: Any, tasks: Sequence[Task], n_points: int, horizon: float | None,
                max_work: float | None) -> None:
    """Refuse, before any task runs, a sweep whose simulations' steps alone exceed the
    work limit: every point's initial conditions, for the spec's baseline and one
    threshold at least, over the horizon at the largest step of the spec's loop (a
    point's certified spike rates are known once it is certified: each task checks its
    own run with them, :func:`~spikecert.simulate.study.run_case`)."""
    from ..simulate.cases import WorkEstimate, check_work, short_number
    from ..simulate.study import case_work

    options = _options(max_work)
    T = float(study.simulation.horizon if horizon is None else horizon)
    trajectories = sum(t.ic_range[1] - t.ic_range[0] for t in tasks if t.ic_range is not None)
    kinds = study.cases[:2]  # the baseline and the first threshold
    work = sum((case_work(c, None, horizon=T, trajectories=trajectories, options=options) for c in kinds),
               WorkEstimate())
    check_work(work, options.max_work, f"horizon {short_number(T, 6)} s x {work.trajectories} trajectories: "
               f"the initial conditions of {n_points} points, x {len(kinds)} cases at least",
               shorten="--horizon, --max-ics, fewer points")


@dataclass(frozen=True)
class SweepPlan:
    """The tasks of a sweep and what the table's metadata records."""

    axes: tuple[Axis, ...]
    points: tuple[dict[str, float], ...]
    tasks: tuple[Task, ...]
    metadata: dict[str, Any]


def plan(source: Any, grid: Mapping[str, Any] | Iterable[str] | Sequence[Axis], *, simulate: bool = False,
         horizon: float | None = None, max_ics: int | None = None, ics_per_task: int | None = None,
         max_work: float | None = None) -> SweepPlan:
    """The tasks of a sweep of ``source`` (a spec file's path, a Study or a ClosedLoop)
    over ``grid``; the spec is read and checked here (a bad spec or grid is a
    :class:`SpecError` before anything runs), and so is the work of the simulations
    against ``max_work`` (``SimulationOptions.max_work``; None: its default)."""
    from ..certify.core import as_study
    from ..spec.loader import read_spec_data, spec_name_hint, spec_source

    axes = tuple(grid) if isinstance(grid, (list, tuple)) and all(isinstance(a, Axis) for a in grid) \
        else tuple(axes_from_grid(grid))  # type: ignore[arg-type]
    if horizon is not None and not horizon > 0:
        raise SpecError("must be positive", path="horizon", found=horizon)
    for name, n in (("max_ics", max_ics), ("ics_per_task", ics_per_task)):
        if n is not None and (int(n) != n or n < 1):
            raise SpecError("must be a positive integer", path=name, found=n)
    data = None
    where: str | None
    sha: str | None
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        data, raw = read_spec_data(path)
        study = as_study(path)
        name_hint, where, sha = spec_name_hint(path), spec_source(path), hashlib.sha256(raw).hexdigest()
    else:
        study = as_study(source)
        name_hint, where, sha = study.name, study.source, study.sha256
    spiking = tuple(_spiking(study))
    check_axes(axes, data, spiking)
    if simulate and study.simulation is None:
        raise SpecError("is missing", path="simulation", file=where,
                        expected="a [simulation] table (horizon, window, grid) to simulate")
    grid_points = points(axes)
    if data is not None:  # the threshold axes fit the spec (before any task runs)
        point_data(data, axes, grid_points[0], spiking)
    tasks = []
    for k, values in enumerate(grid_points):
        base = Task(point=k, values=tuple(values.items()), axes=axes, data=data,
                    study=study if data is None else None, spiking=spiking, name_hint=name_hint,
                    source=where, sha256=sha, simulate=simulate, horizon=horizon, max_ics=max_ics,
                    max_work=max_work)
        if not simulate:
            tasks.append(base)
            continue
        n = len(_ics(study, _max_ics(base)))  # a parameter does not change the number of initial conditions
        size = n if ics_per_task is None else int(ics_per_task)
        for c, start in enumerate(range(0, max(n, 1), max(size, 1))):
            tasks.append(Task(**{**base.__dict__, "chunk": c, "ic_range": (start, min(start + size, n))}))
    if simulate:
        _check_work(study, tasks, len(grid_points), horizon, max_work)
    meta = metadata_of(where, sha, axes, simulate)
    return SweepPlan(axes=axes, points=tuple(grid_points), tasks=tuple(tasks), metadata=meta)


#: Seconds between two calls of :func:`run_plan`'s watchdog while tasks are pending.
WATCH_INTERVAL = 1.0


def run_plan(p: SweepPlan, *, jobs: int | None = None, executor: Executor | None = None,
             progress: Callable[[int], None] | None = None, watchdog: Callable[[], None] | None = None) -> Any:
    """Run the tasks of ``p``: on ``executor`` when given (any
    :class:`concurrent.futures.Executor`, e.g. a Dask ``Client.get_executor()``), else
    in this process for ``jobs=1``, else on a process pool of ``jobs`` workers (default:
    every core).  Returns the table (:func:`~spikecert.sweep.results.assemble`).

    ``watchdog`` is called every ``WATCH_INTERVAL`` (1) seconds while tasks are pending
    on a pool or an executor; what it raises stops the sweep (e.g.
    :class:`~spikecert.sweep.cluster.WorkerWatch`: a Dask cluster without workers)."""
    from .._optional import require

    require("pandas", "sweep", "a sweep's table")  # before the tasks run, not after (issue 24.3)
    simulate = any(t.simulate for t in p.tasks)
    results: list[TaskResult] = []
    if executor is None and (jobs == 1 or len(p.tasks) <= 1):
        for task in p.tasks:
            results.append(run_task(task))
            if progress:
                progress(1)
    else:
        from .._workers import spawning, worker_pool

        with contextlib.ExitStack() as stack:
            pool: Executor = executor if executor is not None else stack.enter_context(worker_pool(
                min(jobs or os.cpu_count() or 1, len(p.tasks)), initializer=warm_worker, initargs=(simulate,)))
            with spawning() if executor is None else contextlib.nullcontext():
                pending: set[Future] = {pool.submit(run_task, task) for task in p.tasks}
            while pending:
                done, pending = wait(pending, timeout=WATCH_INTERVAL, return_when=FIRST_COMPLETED)
                for future in done:
                    results.append(future.result())
                    if progress:
                        progress(1)
                if pending and watchdog is not None:
                    watchdog()
    return assemble(p, results)


def sweep(spec: Any, grid: Mapping[str, Any] | Iterable[str], *, simulate: bool = False,
          horizon: float | None = None, max_ics: int | None = None, jobs: int | None = None,
          executor: Executor | None = None, ics_per_task: int | None = None,
          progress: Callable[[int], None] | None = None) -> Any:
    """Certify (and simulate) ``spec`` at every point of ``grid``: one row per (point, case).

    Parameters
    ----------
    spec
        A spec file's path (every axis allowed), or a :class:`~spikecert.model.Study` /
        :class:`~spikecert.model.ClosedLoop` (the axes ``delta`` and ``ics`` only: it has
        no ``[parameters]``).
    grid
        ``{name: values}``, values a sequence of numbers or a VALUES text
        (``"linspace(5, 20, 4)"``), or ``NAME=VALUES`` texts as ``--grid`` takes.  Names:
        a parameter of the spec's ``[parameters]``, ``delta``, ``delta.<link>`` for each
        link (:data:`spikecert.model.LINKS`), ``ics`` (:mod:`spikecert.sweep.grid`).  Points are the
        cartesian product, the first axis slowest.
    simulate
        Also simulate every point against its certificate (the table's simulation
        columns); ``horizon`` and ``max_ics`` as for :func:`spikecert.simulate`.
    jobs
        Worker processes (default: every core; 1: this process, serially).
    executor
        Any :class:`concurrent.futures.Executor` to run the tasks on instead, e.g.
        ``distributed.Client(address).get_executor()``.  Its workers need spikecert
        importable.
    ics_per_task
        Split a point's initial conditions into tasks of this many (default: one task
        per point); every task certifies its point again.
    progress
        Called with 1 after each finished task.

    Returns
    -------
    pandas.DataFrame
        One row per (point, case), sorted by point then case (the continuous baseline
        first), columns as in :data:`~spikecert.sweep.results.COLUMNS`; a point that
        failed is one row with its ``error``.  ``DataFrame.attrs["spikecert.sweep"]``
        holds the metadata :func:`~spikecert.sweep.results.write_sweep` stores.

    Raises
    ------
    SpecError
        For a spec that does not load, an axis that is not a parameter of it (the
        message lists them), bad values or options.
    ~spikecert.errors.MissingDependency
        Before any point runs, when pandas is not installed (an ImportError naming
        ``pip install 'spikecert[sweep]'``).
    """
    p = plan(spec, grid, simulate=simulate, horizon=horizon, max_ics=max_ics, ics_per_task=ics_per_task)
    return run_plan(p, jobs=jobs, executor=executor, progress=progress)
