"""``spikecert report SPEC -o report.html``: certify, simulate, write one HTML file;
``spikecert report --from-sweep results.parquet -o sweep.html``: the page of a sweep table."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from ..errors import SpecError
from ._common import (
    SPEC_HELP,
    STDIO,
    add_certificate_options,
    add_max_work_option,
    certificate_for,
    check_certificate_options,
    check_output,
    check_run_options,
    check_stdio,
    human_stream,
    input_name,
    max_work,
    progress_reporter,
    read_document,
    read_falsification,
    refuse_options,
    warm_kernels,
    write_text,
)

__all__ = ["add_parser", "run"]



def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report", help="certify and simulate a spec, write a self-contained HTML report",
        description="Certify and simulate SPEC (or read saved JSON) and write one self-contained HTML file: "
                    "verdict, certificate table, bounds, plots, validation, reproducibility. Exit 0 when "
                    "certified and sound, 1 otherwise, 2 on bad input. With --from-sweep TABLE it writes the page "
                    "of a `spikecert sweep` table instead (trade-off, heat maps, Pareto front, every row); SPEC is "
                    "then optional: given, it must be the sweep's spec (same sha256).")
    p.add_argument("spec", nargs="?", metavar="SPEC",
                   help=SPEC_HELP + "; required unless --from-sweep (then optional, checked against the sweep's)")
    p.add_argument("-o", "--output", required=True, metavar="HTML", help="the report file to write ('-' = stdout)")
    p.add_argument("--from-json", nargs="+", metavar=("CERT.json", "SIM.json"),
                   help="build from saved `certify --json` (and `simulate --json`) output; nothing is recomputed "
                        "('-' = stdin) for one of them")
    p.add_argument("--from-sweep", metavar="TABLE",
                   help="write the page of a `spikecert sweep` table (Parquet or CSV, '-' = stdin); nothing is "
                        "recomputed; not with --from-json or the simulation options; exit 0 when written")
    p.add_argument("--delta", type=float, action="append", metavar="D",
                   help="threshold to analyse (all neurons equal); repeatable; default: the spec's")
    p.add_argument("--workers", type=int, metavar="N", help="simulation threads (default: all CPUs)")
    p.add_argument("--horizon", type=float, metavar="T", help="override the spec's horizon (a quick look)")
    p.add_argument("--max-ics", type=int, metavar="N",
                   help="simulate at most N initial conditions, evenly subsampled (a quick look; the report says so)")
    add_max_work_option(p, "a simulation")
    p.add_argument("--attained", metavar="FALSIFY.json",
                   help="show what a falsify run of this spec attained: each bound as [attained, certified] "
                        "('-' = stdin)")
    p.add_argument("--no-simulate", action="store_true",
                   help="certify only (no plots, no validation); not with --workers, --horizon, --max-ics, nor a "
                        "SIM.json in --from-json")
    add_certificate_options(p)
    p.add_argument("--verify", action="store_true",
                   help="re-check the certificate with `spikecert verify`'s checker; the page says 'rigorously "
                        "verified' only when every claim was, else 'k of n claims rigorously verified; not verified: "
                        "...'; exit 1 also when the checker refutes a claim; not with --from-sweep")
    p.add_argument("--quiet", action="store_true", help="no progress, no summary line")
    p.set_defaults(run=run)


def _validate_args(args: argparse.Namespace) -> None:
    check_run_options(args)
    if args.from_sweep is not None:
        refuse_options([("--from-json", args.from_json), ("--delta", args.delta), ("--workers", args.workers),
                        ("--horizon", args.horizon), ("--max-ics", args.max_ics), ("--max-work", args.max_work),
                        ("--attained", args.attained),
                        ("--no-simulate", args.no_simulate), ("--certificate", args.certificate),
                        ("--no-cache", args.no_cache), ("--verify", args.verify)],
                       "cannot be combined with --from-sweep",
                       "the settings of the sweep (re-run `spikecert sweep` to change them)")
    elif args.spec is None:
        raise SpecError("is required", path="SPEC", expected="a spec file ('-' = stdin), or --from-sweep TABLE")
    if args.from_json is not None:
        if len(args.from_json) > 2:
            raise SpecError("takes CERT.json and optionally SIM.json", path="--from-json", found=args.from_json)
        refuse_options([("--delta", args.delta), ("--workers", args.workers), ("--horizon", args.horizon),
                        ("--max-ics", args.max_ics), ("--max-work", args.max_work), ("--certificate", args.certificate),
                        ("--no-cache", args.no_cache)],
                       "cannot be combined with --from-json",
                       "the settings of the saved JSON (re-run certify/simulate to change them)")
        if args.no_simulate and len(args.from_json) == 2:
            raise SpecError("cannot be combined with a SIM.json in --from-json", path="--no-simulate",
                            expected="--from-json CERT.json alone for a page without the simulation")
    if args.no_simulate:
        refuse_options([("--workers", args.workers), ("--horizon", args.horizon), ("--max-ics", args.max_ics)],
                       "cannot be combined with --no-simulate", "simulation options only when the report simulates")
    check_certificate_options(args)
    check_output(args.output, "--output")
    check_stdio(("SPEC", args.spec), ("--from-json", args.from_json), ("--attained", args.attained),
                ("--certificate", args.certificate), ("--from-sweep", args.from_sweep), stream="stdin")


def _command(args: argparse.Namespace) -> str:
    """The exact command line: ``sys.argv`` when it is this invocation, else rebuilt from ``args``."""
    argv = list(sys.argv)
    if "report" in argv[1:] and args.spec in argv:
        prog = Path(argv[0]).name or "spikecert"
        if prog in ("__main__.py", "-c"):
            prog = "python -m spikecert"
        return shlex.join([prog] + argv[1:]) if prog != "python -m spikecert" else prog + " " + shlex.join(argv[1:])
    parts = ["spikecert", "report", args.spec, "-o", args.output]
    if args.from_json:
        parts += ["--from-json", *args.from_json]
    if args.attained:
        parts += ["--attained", args.attained]
    for d in args.delta or []:
        parts += ["--delta", repr(d)]
    if args.workers is not None:
        parts += ["--workers", str(args.workers)]
    if args.horizon is not None:
        parts += ["--horizon", repr(args.horizon)]
    if args.max_ics is not None:
        parts += ["--max-ics", str(args.max_ics)]
    if args.max_work is not None:
        parts += ["--max-work", repr(args.max_work)]
    if args.certificate:
        parts += ["--certificate", args.certificate]
    parts += [flag for flag, on in (("--no-simulate", args.no_simulate), ("--no-cache", args.no_cache),
                                    ("--verify", args.verify), ("--quiet", args.quiet)) if on]
    return shlex.join(parts)


def _simulate(study, cert, args: argparse.Namespace):
    """Run the study; a simulation that stops (Zeno guard, non-finite state) is reported
    in the page instead of aborting it (a loop that fails its certificate may diverge)."""
    from ..errors import SimulationError
    from ..simulate import SimulationOptions, run_study

    n_ics = len(study.simulation.initial_conditions)
    if args.max_ics is not None:
        n_ics = min(n_ics, args.max_ics)
    n_cases = len(study.cases)
    try:
        with progress_reporter(args.quiet, "simulating", total=n_ics * n_cases) as (advance, _describe):
            return run_study(study, cert, continuous=True, workers=args.workers, progress=advance,
                             horizon=args.horizon, max_ics=args.max_ics,
                             options=SimulationOptions(max_work=max_work(args))), None
    except SimulationError as exc:
        if not args.quiet:
            print(f"spikecert report: simulation stopped: {exc}", file=sys.stderr)
        return None, str(exc)


def _run_sweep(args: argparse.Namespace, t_start: float) -> int:
    """``--from-sweep TABLE``: read and check the table, write its page; exit 0 once written."""
    import dataclasses

    from ..reports.sweep import read_sweep_bytes, read_sweep_table, render_sweep_report

    if args.from_sweep == STDIO:
        if sys.stdin is None or sys.stdin.isatty():
            raise SpecError("is a terminal or closed", file=input_name(STDIO), expected="a sweep table piped in")
        df, meta = read_sweep_bytes(sys.stdin.buffer.read(), input_name(STDIO))
    else:
        df, meta = read_sweep_table(args.from_sweep)
    if args.spec is not None:
        from ..spec import load_spec

        study = load_spec(args.spec)
        if meta.spec_sha256 and study.sha256 and meta.spec_sha256 != study.sha256:
            raise SpecError("was made from another spec, or another version of it (sha256 differs)",
                            file=meta.source, found=meta.spec_sha256[:16],
                            expected=f"sha256 {study.sha256[:16]}... of {study.source}")
        if not meta.spec_sha256:  # a CSV: the page names the spec given
            meta = dataclasses.replace(meta, spec=study.source, spec_sha256=study.sha256)
    text = render_sweep_report(df, meta)
    write_text(args.output, text)
    if not args.quiet:
        n_points, n_failed = df["point"].nunique(), df.loc[df["error"] != "", "point"].nunique()
        where = "standard output" if args.output == STDIO else args.output
        print(f"spikecert report: sweep of {n_points} point(s), {n_failed} failed; wrote {where} "
              f"({len(text.encode('utf-8')) / 1024:.0f} kB, {time.perf_counter() - t_start:.1f} s)",
              file=human_stream(args.output))
    return 0


def run(args: argparse.Namespace) -> int:
    t_start = time.perf_counter()
    _validate_args(args)
    if args.from_sweep is not None:
        return _run_sweep(args, t_start)
    from ..reports import ReportData, render_report
    from ..spec import load_spec

    command = _command(args)
    study = load_spec(args.spec).with_thresholds(args.delta)
    falsification = None if args.attained is None else read_falsification(args.attained, study)
    if args.from_json:
        from ..certify import Certificate
        from ..simulate.document import SimulationDocument

        cert_path = args.from_json[0]
        cert = read_document(cert_path, "certificate", Certificate.from_dict, "spikecert certify --json")
        sim = None
        sources = {"certificate": cert_path}
        if len(args.from_json) == 2 and not args.no_simulate:
            sim_path = args.from_json[1]
            sim = read_document(sim_path, "simulation", SimulationDocument.from_dict, "spikecert simulate --json")
            if sim.spec_sha256 not in (None, cert.spec_sha256):
                raise SpecError("was made from another spec than the certificate (sha256 differs)",
                                file=input_name(sim_path), expected="the simulate JSON of the same spec")
            sources["simulation"] = sim_path
        if cert.spec_sha256 and study.sha256 and cert.spec_sha256 != study.sha256:
            raise SpecError("was made from another version of the spec (sha256 differs)", file=input_name(cert_path),
                            found=cert.spec_sha256[:16], expected=f"sha256 {study.sha256[:16]}... of {study.source}")
        if falsification is not None:
            from ..falsify import attach

            cert = attach(cert, falsification, args.attained)
        data = ReportData.from_documents(cert, sim, study=study, command=command,
                                         sources=dict(kind="json", **sources),
                                         verification=_verified(study, cert, args))
    else:
        if not args.no_simulate and study.simulation is None:
            raise SpecError("is missing", path="simulation", file=study.source,
                            expected="a [simulation] table (horizon, window, grid), or --no-simulate")
        cert = certificate_for(study, args, command="spikecert report")
        if falsification is not None:
            from ..falsify import attach

            cert = attach(cert, falsification, args.attained)
        study_run, sim_error = None, None
        if not args.no_simulate:
            from ..simulate import SimulationOptions
            from ..simulate.study import check_study_work

            # An absurd run is refused now, before the kernels compile (run_study checks it again).
            check_study_work(study, cert, horizon=args.horizon, max_ics=args.max_ics,
                             options=SimulationOptions(max_work=max_work(args)))
            warm_kernels(args.quiet, "report")  # compiles, announced, when the kernels' cache is cold
            study_run, sim_error = _simulate(study, cert, args)
        data = ReportData.from_results(cert, study_run, study=study, command=command, simulation_error=sim_error,
                                       verification=_verified(study, cert, args))
    text = render_report(data)
    write_text(args.output, text)
    if not args.quiet:  # on stderr when the page goes to stdout
        verdict = ("NOT certified" if not data.certified else
                   "stable, NO quantitative bound" if not data.bounds_certified else "certified")
        status = data.validation_status
        if status is not None and data.bounds_certified:
            verdict += {"sound": ", sound", "unvalidated": ", NOT validated (no envelope for some case)"}.get(
                status, ", UNSOUND (envelope violated)")
        where = "standard output" if args.output == STDIO else args.output
        if data.verification is not None:
            verdict += "; " + data.verification.summary_line()
        print(f"spikecert report: {verdict}; wrote {where} ({len(text.encode('utf-8')) / 1024:.0f} kB, "
              f"{time.perf_counter() - t_start:.1f} s)", file=human_stream(args.output))
        if data.certificate.no_bound_reason is not None:
            print(f"spikecert report: why no bound: {data.certificate.no_bound_reason}", file=human_stream(args.output))
    beaten = [] if falsification is None else falsification.beaten
    for case, claim in beaten:
        print(f"spikecert report: {args.attained}: a witness beats the certified {claim.claim} of {case.label}: "
              "a soundness bug, please report it", file=sys.stderr)
    refuted = data.verification is not None and data.verification.counts()["failed"] > 0
    return 0 if data.ok and not beaten and not refuted else 1


def _verified(study, cert, args: argparse.Namespace):
    """With ``--verify``: the checker's outcome for the certificate the page shows."""
    if not args.verify:
        return None
    from ..verify import verify

    return verify(study, cert, name=args.from_json[0] if args.from_json else "the certificate")

