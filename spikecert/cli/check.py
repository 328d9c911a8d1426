"""``spikecert check SPEC_OR_DIR...``: the CI gate over many specs (see docs/ci.md).

Prints one line per spec (PASS / FAIL / ERROR, name, path, time, what failed) and a
summary; writes JUnit XML, a JSON report and baselines on request.  Exit code: 4 if
spikecert itself failed on a spec (a bug), else 2 if any spec could not be checked, else
1 if any spec is not certified, has vacuous bounds (unless --allow-vacuous), regressed or failed
validation, else 0
(:func:`spikecert.ci.runner.exit_code`; the --help text: ``spikecert.cli.EXIT_CODES``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import TypeVar

from .. import __version__
from ..errors import SpecError
from ._common import (
    STDIO,
    add_max_work_option,
    banner,
    check_output,
    check_output_directory,
    check_stdio,
    human_stream,
    make_directories,
    max_work,
    progress_reporter,
    refuse_options,
    write_atomic,
    write_json,
    write_text,
)

__all__ = ["add_parser", "run", "format_line"]

T = TypeVar("T")


def add_parser(sub: argparse._SubParsersAction) -> None:
    from ..ci.baseline import DEFAULT_MAX_REGRESSION
    from ..ci.validation import DEFAULT_VALIDATE_HORIZON, DEFAULT_VALIDATE_INITIAL

    p = sub.add_parser(
        "check", help="certify many specs for CI: one line per spec, JUnit XML, baselines",
        description="Certify every spec (directories are searched recursively for *.toml, hidden "
                    "directories skipped), or with --verify DIR re-check each spec's stored certificate instead.")
    p.add_argument("specs", nargs="+", metavar="SPEC_OR_DIR",
                   help="spec files and/or directories; one '-' at most ('-' = stdin, read as JSON when it "
                        "begins with '{', else as TOML)")
    p.add_argument("--junit", metavar="PATH",
                   help="write JUnit XML (one testsuite per spec, one testcase per check) ('-' = stdout)")
    p.add_argument("--json", metavar="PATH", help="write a JSON report with every certificate ('-' = stdout)")
    p.add_argument("--verify", metavar="DIR",
                   help="do not certify: re-check each spec's stored certificate DIR/<spec path>.cert.json "
                        "(designs/arm.toml -> DIR/designs/arm.cert.json, written by `spikecert certify SPEC --json`) "
                        "with `spikecert verify`'s checker; a missing certificate, another spec's or one without "
                        "witnesses is an error (exit 2); a claim not rigorously verified fails the spec (exit 1) and "
                        "is a <failure> in the JUnit XML")
    p.add_argument("--validate", action="store_true",
                   help="also simulate a few initial conditions per threshold; fail on any envelope violation")
    p.add_argument("--validate-horizon", type=float, default=None, metavar="T",
                   help=f"horizon of --validate in seconds (default {DEFAULT_VALIDATE_HORIZON:g}, "
                        "or the spec's if shorter); only with --validate")
    p.add_argument("--validate-initial", type=int, default=None, metavar="N",
                   help=f"initial conditions per threshold for --validate (default {DEFAULT_VALIDATE_INITIAL}); "
                        "only with --validate")
    add_max_work_option(p, "a --validate run")
    p.add_argument("--baseline", metavar="DIR",
                   help="compare each certificate with its baseline in DIR (a missing file is a note); a "
                        "directory: '-' is not accepted, nor a spec from stdin")
    p.add_argument("--max-regression", type=float, default=None, metavar="FRAC",
                   help="relative worsening of a margin or bound that fails --baseline "
                        f"(default {DEFAULT_MAX_REGRESSION:g} = {100 * DEFAULT_MAX_REGRESSION:g}%%); only with "
                        "--baseline")
    p.add_argument("--write-baseline", metavar="DIR",
                   help="save each certificate's figures as the baseline in DIR (created if missing); a "
                        "directory: '-' is not accepted, nor a spec from stdin")
    p.add_argument("--allow-vacuous", action="store_true",
                   help="pass a certified spec whose bounds are vacuous (the bound_quality check warns: an envelope "
                        "constant, ultimate bound, spike rate or dwell time far beyond anything usable; criteria: "
                        "the vacuous_* tolerances); by default such a spec fails")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="check N specs at a time, each in its own process (default 1; the lines, reports and "
                        "exit code are the same for every N, in the order the specs were found)")
    p.add_argument("--quiet", action="store_true", help="no progress, no summary: only specs that did not pass "
                   "(these lines go to stderr when --junit or --json is '-')")
    p.set_defaults(run=run)


def _preflight(args: argparse.Namespace) -> None:
    """Reject bad options before spending minutes certifying."""
    if args.max_regression is not None and not (math.isfinite(args.max_regression) and args.max_regression >= 0):
        raise SpecError("must be a finite number >= 0", path="--max-regression", found=args.max_regression,
                        expected="a relative allowance such as 0.1 (= 10 %)")
    if args.validate_horizon is not None and not (math.isfinite(args.validate_horizon) and args.validate_horizon > 0):
        raise SpecError("must be positive", path="--validate-horizon", found=args.validate_horizon)
    if args.validate_initial is not None and args.validate_initial < 1:
        raise SpecError("must be >= 1", path="--validate-initial", found=args.validate_initial)
    if args.baseline is None:
        refuse_options([("--max-regression", args.max_regression)], "applies only with --baseline",
                       "--baseline DIR to compare against, or no --max-regression")
    if not args.validate:
        refuse_options([("--validate-horizon", args.validate_horizon), ("--validate-initial", args.validate_initial)],
                       "applies only with --validate", "--validate to simulate, or neither option")
    if args.max_work is not None and not args.validate:
        raise SpecError("applies to --validate only", path="--max-work", expected="--validate --max-work N")
    max_work(args)
    if args.jobs < 1:
        raise SpecError("must be >= 1", path="--jobs", found=args.jobs, expected="a number of processes")
    check_stdio(("SPEC_OR_DIR", args.specs), stream="stdin")
    check_stdio(("--junit", args.junit), ("--json", args.json))
    if args.verify is not None:
        if args.verify == STDIO or STDIO in args.specs:
            raise SpecError("takes a directory, and specs as files (their paths name their certificates)",
                            path="--verify", found=args.verify if args.verify == STDIO else "a spec from stdin",
                            expected="--verify DIR with spec files")
        if not Path(args.verify).is_dir():
            raise SpecError("is not a directory", path="--verify", found=args.verify,
                            expected="the directory of the stored certificates (DIR/<spec path>.cert.json)")
    for option, directory in (("--baseline", args.baseline), ("--write-baseline", args.write_baseline)):
        if directory == STDIO:
            raise SpecError("takes a directory, not standard output or input", path=option, found=directory,
                            expected="a directory of baseline files")
        if directory is not None and STDIO in args.specs:
            raise SpecError("cannot key the baseline of a spec read from standard input", path=option,
                            expected="the spec as a file (its path names its baseline)")
    if args.baseline is not None and not Path(args.baseline).is_dir():
        raise SpecError("is not a directory", path="--baseline", found=args.baseline,
                        expected="a directory written by spikecert check --write-baseline DIR")
    check_output_directory(args.write_baseline, "--write-baseline")
    for option, target in (("--junit", args.junit), ("--json", args.json)):
        check_output(target, option)


def _given(value: T | None, default: T) -> T:
    """An option's value, or its default when it was not given."""
    return default if value is None else value


def format_line(outcome, name_width: int = 0) -> str:
    """``PASS  name  (path)  1.23 s  [reasons]`` for one :class:`~spikecert.ci.runner.SpecOutcome`."""
    label = {"pass": "PASS", "fail": "FAIL", "error": "ERROR"}[outcome.status]
    line = f"{label:<5}  {outcome.name:<{name_width}}  ({outcome.path.as_posix()})  {outcome.wall_time_s:.2f} s"
    if outcome.reasons:
        line += "  " + "; ".join(outcome.reasons)
    if outcome.certificate is not None and outcome.status != "error":
        warned = [c.id for c in outcome.certificate.checks if c.status == "warn"]
        if warned:
            line += "  (warn: " + ", ".join(warned) + ")"
    return line


def _detail_lines(outcome) -> list[str]:
    from ..ci.baseline import format_comparison

    lines = []
    if outcome.comparison is not None:
        lines += format_comparison(outcome.comparison)
    if outcome.validation is not None:
        v = outcome.validation
        lines.append(f"validation {v.status} ({v.horizon:g} s, {v.wall_time_s:.2f} s):")
        lines += [f"  {e.status.upper():<4}  {e.delta}: {e.detail}" for e in v.entries]
    return ["       " + line for line in lines]


def run(args: argparse.Namespace) -> int:
    from ..ci.baseline import DEFAULT_MAX_REGRESSION, baseline_file, baseline_payload
    from ..ci.junit import junit_xml
    from ..ci.runner import check_specs, discover_specs, exit_code, summarize
    from ..ci.validation import DEFAULT_VALIDATE_HORIZON, DEFAULT_VALIDATE_INITIAL

    _preflight(args)
    started = time.perf_counter()
    specs = discover_specs(args.specs)
    # Human output goes to stdout, or to stderr when stdout carries the JSON report or the
    # JUnit XML.  While the progress bar is live, rich replaces sys.stdout/sys.stderr by
    # proxies that print above the bar: use them on a terminal, and the original stream
    # when redirected.
    out = human_stream(args.junit, args.json)
    to_stdout = out is sys.stdout
    on_terminal = out.isatty()
    if not args.quiet:
        print(banner("check", *args.specs), file=out, flush=True)
    outcomes = []
    width = 30  # names are known only after loading: a fixed column
    with progress_reporter(args.quiet, "checking", total=len(specs)) as (advance, describe):
        stream = (sys.stdout if to_stdout else sys.stderr) if on_terminal else out
        for outcome in check_specs(specs, jobs=args.jobs, progress=describe, verify_dir=args.verify,
                                   baseline_dir=args.baseline,
                                   max_regression=_given(args.max_regression, DEFAULT_MAX_REGRESSION),
                                   run_validation=args.validate,
                                   validate_horizon=_given(args.validate_horizon, DEFAULT_VALIDATE_HORIZON),
                                   validate_initial=_given(args.validate_initial, DEFAULT_VALIDATE_INITIAL),
                                   allow_vacuous=args.allow_vacuous, validate_max_work=max_work(args)):
            outcomes.append(outcome)
            advance()
            if not args.quiet or outcome.status != "pass":
                print(format_line(outcome, width), file=stream, flush=True)
                for line in _detail_lines(outcome):
                    print(line, file=stream, flush=True)
    code = exit_code(outcomes)
    if args.junit is not None:
        write_text(args.junit, junit_xml(outcomes))
    if args.json is not None:
        write_json(args.json, {"format": "spikecert-check", "version": 1, "spikecert": __version__,
                               "summary": summarize(outcomes),
                               "specs": [o.to_dict() for o in outcomes]})
    written = []
    if args.write_baseline is not None:
        for o in outcomes:
            if o.certificate is None:
                continue
            target = baseline_file(args.write_baseline, o.path)
            make_directories(target.parent)
            write_atomic(target, json.dumps(baseline_payload(o.certificate, o.path), indent=2,
                                            allow_nan=False) + "\n")
            written.append(target)
    if not args.quiet:
        s = summarize(outcomes)
        parts = [f"{s['passed']} passed", f"{s['failed']} failed", f"{s['errors']} error" +
                 ("s" if s["errors"] != 1 else "")]
        if args.baseline is not None:
            missing = sum(o.comparison is not None and o.comparison.missing for o in outcomes)
            improved = sum(o.comparison is not None and o.comparison.improved for o in outcomes)
            regressed = sum(o.comparison is not None and o.comparison.regressed for o in outcomes)
            parts.append(f"baseline: {regressed} regressed, {improved} improved"
                         + (f", {missing} without baseline" if missing else ""))
        print(f"spikecert check: {s['specs']} spec{'s' if s['specs'] != 1 else ''}: " + ", ".join(parts)
              + f" in {time.perf_counter() - started:.1f} s (exit {code})", file=out)
        if args.junit is not None and args.junit != STDIO:
            print(f"JUnit XML: {args.junit}", file=out)
        if written:
            print(f"baseline: wrote {len(written)} file(s) below {args.write_baseline}", file=out)
    return code
