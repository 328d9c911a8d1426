"""``spikecert simulate SPEC``: simulate every threshold and the baseline, validate
every trajectory against the certified envelope.

The numerical stack (spec loader, certify, simulator: numpy, scipy, cvxpy, numba) is
imported when the command runs, not when the parser is built.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING

from .. import __version__
from ..errors import SpecError
from . import EXIT_FAIL, EXIT_OK
from ._common import (
    SPEC_HELP,
    add_certificate_options,
    add_max_work_option,
    banner,
    certificate_for,
    check_certificate_options,
    check_output,
    check_run_options,
    check_stdio,
    max_work,
    progress_reporter,
    read_falsification,
    refuse_options,
    warm_kernels,
    write_json,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..simulate import StudyRun

__all__ = ["add_parser", "run", "render"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate the hybrid loop and validate the certified bounds",
                       description="Simulate every threshold (and the continuous baseline) from the spec's "
                                   "initial conditions; check each trajectory against the certified envelope. A "
                                   "network spec ([network], THEORY section 10) is simulated as one loop from its "
                                   "agents' x0 over --horizon (default 10 s) against its compositional and monolithic "
                                   "bounds and dwell times (docs/cli.md).")
    p.add_argument("spec", help=SPEC_HELP)
    p.add_argument("--delta", type=float, action="append", metavar="D",
                   help="threshold to simulate (all neurons equal); repeatable; default: the spec's")
    baseline = p.add_mutually_exclusive_group()
    baseline.add_argument("--continuous", dest="continuous", action="store_true", default=None,
                          help="also run the continuous baseline (default)")
    baseline.add_argument("--no-continuous", dest="continuous", action="store_false", default=None,
                          help="skip the baseline")
    p.add_argument("--json", metavar="PATH", help="write the results JSON to PATH ('-' = stdout)")
    p.add_argument("--mat", metavar="PATH",
                   help="write the results as a MATLAB .mat file to PATH ('-' = binary to stdout): struct "
                        "'simulation' (the JSON's fields, per-initial-condition arrays in runs(k).per_ic, each "
                        "figure run as a hybrid arc t, j, x in figure(k).arc) and struct 'certificate'")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="threads (default: all cores)")
    p.add_argument("--horizon", type=float, default=None,
                   help="override the spec's horizon (a network spec: the horizon, default 10 s)")
    p.add_argument("--max-ics", type=int, default=None, metavar="N", help="use at most N initial conditions")
    add_max_work_option(p, "a simulation")
    p.add_argument("--replay", metavar="FALSIFY.json",
                   help="instead of the spec's initial conditions, run every witness of a falsification "
                        "(spikecert falsify --json) again and measure its claim against the certificate ('-' = stdin); "
                        "with --delta, --json and --quiet only")
    add_certificate_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    p.set_defaults(run=run)


def validate_args(args: argparse.Namespace) -> None:
    check_run_options(args)
    check_output(getattr(args, "json", None), "--json")
    check_output(getattr(args, "mat", None), "--mat")
    check_stdio(("SPEC", args.spec), ("--replay", getattr(args, "replay", None)),
                ("--certificate", getattr(args, "certificate", None)), stream="stdin")
    if getattr(args, "replay", None):
        refuse_options([("--certificate", args.certificate), ("--mat", args.mat), ("--horizon", args.horizon),
                        ("--max-ics", args.max_ics), ("--workers", args.workers), ("--no-cache", args.no_cache),
                        ("--continuous" if args.continuous else "--no-continuous", args.continuous is not None)],
                       "cannot be combined with --replay",
                       "--replay with --delta, --json, --quiet only: every witness runs as it was found, against a "
                       "certificate made here")
    check_certificate_options(args)
    check_stdio(("--json", getattr(args, "json", None)), ("--mat", getattr(args, "mat", None)))


def simulate_spec(args: argparse.Namespace, *, record_arcs: bool = False):
    """Load, certify (or reuse a certificate: :func:`certificate_for`) and simulate."""
    from ..simulate import SimulationOptions, run_study
    from ..simulate.study import check_study_work
    from ..spec import load_spec

    validate_args(args)
    study = load_spec(args.spec).with_thresholds(args.delta)
    if study.simulation is None:
        raise SpecError("is missing", path="simulation", file=study.source,
                        expected="a [simulation] table (horizon, window, grid)")
    n_ics = len(study.simulation.initial_conditions)
    if args.max_ics is not None:
        n_ics = min(n_ics, args.max_ics)
    continuous = args.continuous is not False  # the baseline runs unless --no-continuous
    n_cases = len(study.cases) - (0 if continuous else 1)
    cert = certificate_for(study, args, command="spikecert simulate")
    options = SimulationOptions(max_work=max_work(args))
    # An absurd run is refused now, before the kernels compile (run_study checks it again).
    check_study_work(study, cert, continuous=continuous, horizon=args.horizon, max_ics=args.max_ics,
                     options=options)
    warm_kernels(args.quiet, "simulate")  # compiles, announced, when the kernels' cache is cold
    with progress_reporter(args.quiet, "simulating", total=n_ics * n_cases) as (advance, _describe):
        result = run_study(study, cert, continuous=continuous, workers=args.workers,
                           progress=advance, horizon=args.horizon, max_ics=args.max_ics, record_arcs=record_arcs,
                           options=options)
    return study, cert, result


def replay_witnesses(args: argparse.Namespace) -> int:
    """``simulate --replay``: every witness run again, measured against a fresh certificate."""
    from ..certify import certify
    from ..certify.result import jsonable
    from ..falsify import replay
    from ..falsify.document import REPLAY_FORMAT, REPLAY_VERSION
    from ..simulate import SimulationOptions
    from ..spec import load_spec

    validate_args(args)
    study = load_spec(args.spec)
    doc = read_falsification(args.replay, study)
    spiking = [c.threshold for c in doc.cases if c.threshold is not None]
    if args.delta is None and spiking and all(t.uniform is not None for t in spiking) and \
            {t.key for t in spiking} - {c.key for c in study.spiking_cases}:
        study = study.with_thresholds([float(t.uniform) for t in spiking if t.uniform is not None])
    else:
        study = study.with_thresholds(args.delta)
    with progress_reporter(args.quiet, "certifying") as (_adv, describe):
        cert = certify(study, progress=describe)
    replayed = replay(study, cert, doc, options=SimulationOptions(max_work=max_work(args)))
    write_json(args.json, jsonable(dict(
        format=REPLAY_FORMAT, version=REPLAY_VERSION, spikecert=__version__, falsification=args.replay,
        claims=[dict(case=r.case, claim=r.claim, stored=r.stored, replayed=r.replayed, certified=r.certified,
                     reproduced=r.reproduced, beaten=r.result.beaten) for r in replayed])))
    if not args.quiet and args.json != "-":
        print(banner("simulate", args.spec))
        from rich.console import Console
        from rich.markup import escape
        from rich.table import Table

        table = Table(title=f"spikecert simulate --replay {escape(args.replay)}")
        for col in ("case", "claim", "stored", "replayed", "certified", "reproduced", "beaten"):
            table.add_column(col)
        for r in replayed:
            table.add_row(escape(r.case), r.claim, _num(r.stored, ".10g"), _num(r.replayed, ".10g"),
                          _num(r.certified, ".6g"), "yes" if r.reproduced else "[yellow]no[/]",
                          "[bold red]yes[/]" if r.result.beaten else "no")
        Console(width=150).print(table)
    for r in replayed:
        if r.result.beaten:
            print(f"spikecert simulate: SOUNDNESS BUG: {r.case}: the witness of {r.claim} attains {r.replayed:.6g}, "
                  f"beyond the certified {r.certified:.6g}", file=sys.stderr)
    if not cert.certified:
        print("spikecert simulate: the spec is not certified: nothing to replay against", file=sys.stderr)
    return EXIT_OK if cert.certified and not any(r.result.beaten for r in replayed) else EXIT_FAIL


def run(args: argparse.Namespace) -> int:
    from ..spec.loader import read_spec_data
    from ..spec.network import is_network_spec

    if args.spec != "-":  # a network spec is told by its data (standard input: single loops only)
        data, _raw = read_spec_data(args.spec)
        if is_network_spec(data):
            from ._network import simulate_network_spec

            return simulate_network_spec(args, data)
    if getattr(args, "replay", None):
        return replay_witnesses(args)
    _study, _cert, result = simulate_spec(args, record_arcs=args.mat is not None)
    write_json(args.json, result.to_dict())
    if args.mat is not None:
        from ..export import simulation_to_mat

        simulation_to_mat(result, args.mat)
    if not args.quiet and "-" not in (args.json, args.mat):
        print(banner("simulate", args.spec))
        render(result)
    if not result.certificate.certified:
        print("spikecert simulate: the spec is not certified (failed: "
              + ", ".join(c.id for c in result.certificate.failed()) + "): there is no envelope to validate",
              file=sys.stderr)
        return EXIT_FAIL
    for r in result.runs:
        for v in r.violations:
            print(f"spikecert simulate: envelope violated: {r.label}, initial condition "
                  f"#{v['initial_condition']} x_p(0) = {v['x_p0']}, at t = {v['t']:.6g} by {v['excess']:.3g}",
                  file=sys.stderr)
        for v in r.dwell_violations:
            print(f"spikecert simulate: dwell time violated: {r.label}, neuron {tuple(v['neuron'])}: measured "
                  f"inter-spike time {v['measured']:.6g} s < certified {v['bound']:.6g} s", file=sys.stderr)
        for _k, message in r.batch.stops:
            print(f"spikecert simulate: dwell time violated (spiking faster than certified): {message}",
                  file=sys.stderr)
    from ..cases import by_case

    for labels, reason in by_case((r.label, r.reason or "") for r in result.runs if r.status == "unvalidated"):
        print(f"spikecert simulate: not validated: {', '.join(labels)}: {reason}", file=sys.stderr)
    for label in result.figure_violations:
        print(f"spikecert simulate: the figure run of {label} left its envelope or beat its dwell time",
              file=sys.stderr)
    return EXIT_OK if result.sound else EXIT_FAIL


def _num(x, fmt: str = ".4g") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def _isi(run) -> str:
    import numpy as np

    measured = run.min_interspike_measured
    bound = run.dwell_bound
    if measured is None:
        return "-"
    m = float(np.min(measured))
    b = "-" if bound is None else f"{float(np.min(bound)):.3g}"
    return f"{m:.3g} / {b}"


def render(result: StudyRun, file=None) -> None:
    """Print the reference table (rich) and the validation verdict."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from ..cases import cases_text
    from ..simulate.study import LOOSE_CONSERVATISM

    console = Console(file=file or sys.stdout, width=150)
    w0, w1 = result.window
    table = Table(title=f"spikecert simulate: {result.name}  (horizon {result.horizon:g} s, "
                        f"window [{w0:g}, {w1:g}])")
    for col in ("Delta", "ICs", "mean total spike rate [1/s]", f"mean max|x_p| [{w0:g},{w1:g}]",
                "worst max|x_p|", "predicted ultimate", "conservatism", "envelope violations",
                "worst margin", "min ISI measured / certified [s]", "validation", "wall [s]"):
        table.add_column(col, justify="right")
    for r in result.runs:
        b = r.batch
        table.add_row(escape(r.case.text()), str(b.n_initial_conditions),
                      "-" if b.continuous else _num(b.mean_spike_rate, ".1f"), _num(b.mean_window_max_norm),
                      _num(b.worst_window_max_norm),
                      _num(None if r.bound is None else r.bound.ultimate_bound_xp), _num(r.conservatism, ".3g"),
                      "-" if b.envelope is None else str(b.envelope_violations), _num(b.worst_margin, ".3g"),
                      _isi(r), r.status, f"{b.wall_time_s:.2f}")
    console.print(table)
    console.print("mean total spike rate: spikes of all neurons / horizon, averaged over initial conditions; "
                  "conservatism: predicted ultimate bound / mean window max; worst margin: smallest "
                  "envelope(t) - |x_p(t)| over all recorded instants (the envelope: the certified family's minimum "
                  "over its terms c_k exp(-sigma_k t)|X0| + b_k); min ISI: the smallest "
                  "measured inter-spike time against the certified one valid from t = 0.")
    low = [r for r in result.runs if r.conservatism is not None and r.conservatism < 1]
    if low:
        names = escape(", ".join(r.case.text() for r in low))
        console.print(f"[yellow]note[/]: conservatism < 1 for {names}: the window max exceeds the ultimate "
                      "bound, which bounds limsup |x_p| only; the transient has not decayed by the window "
                      "(the envelope, which holds for all t, was not violated). Use a longer horizon to "
                      "compare with the limit.")
    high = [r for r in result.runs if r.conservatism is not None and r.conservatism > LOOSE_CONSERVATISM]
    if high:
        names = escape(", ".join(f"{r.case.text()} ({r.conservatism:.3g})" for r in high))
        console.print(f"[yellow]note[/]: conservatism > {LOOSE_CONSERVATISM:g} for {names}: the ultimate bound "
                      "is that many times the measured window max. It bounds the worst case over every noise, "
                      "disturbance and spike timing the spec allows; these runs met a small part of it, or "
                      "barely left the target (a window max near 0, e.g. from the target itself). The bound "
                      "holds but says little about these runs: `spikecert falsify` searches for the worst case.")
    status = result.status
    if not result.certificate.certified:
        verdict = "[bold red]NOT CERTIFIED[/]: nothing to validate"
    elif status == "sound":
        verdict = "[bold green]SOUND[/]: no trajectory left the certified envelope or beat the dwell time"
    elif status == "unsound":
        verdict = "[bold red]UNSOUND[/]: a trajectory left the certified envelope or beat the dwell time"
    else:
        missing = escape(cases_text((u["case"], u["reason"]) for u in result.unvalidated))
        verdict = f"[bold yellow]UNVALIDATED[/]: nothing to check the simulation against for {missing}"
    console.print(f"{verdict}  ({result.wall_time_s:.2f} s)")
