"""``spikecert sweep SPEC --grid NAME=VALUES ...``: certify (and simulate) every point
of a grid; one table row per (point, case), written as Parquet or CSV.

Exit 0 when every point ran (certified or not: it is a sweep), 1 when some point
failed (its row has the error), 2 for bad input.  The numerical stack, pandas and Dask
are imported when the command runs.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any

from ..errors import SpecError
from ..sweep.cluster import DEFAULT_TIMEOUT  # the standard library only: the parser imports no Dask
from . import EXIT_FAIL, EXIT_OK
from ._common import (
    SPEC_HELP,
    add_max_work_option,
    banner,
    check_output,
    check_stdio,
    human_stream,
    max_work,
    progress_reporter,
    refuse_options,
)

__all__ = ["add_parser", "run", "render", "MAX_TABLE_ROWS"]

MAX_TABLE_ROWS = 40  # rows of the summary table; the file has them all


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="certify (and simulate) a spec over a grid of parameters and thresholds",
                       description="Certify every point of the cartesian product of the --grid axes (and with "
                                   "--simulate simulate it against its certificate); one row per (point, case).")
    p.add_argument("spec", help=SPEC_HELP.split(" ('-'")[0] + " (a file: each point is read from it)")
    p.add_argument("--grid", action="append", metavar="NAME=VALUES", default=[],
                   help="an axis (repeatable): NAME a parameter of the spec's [parameters], delta (every "
                        "threshold), delta.LINK (one link's, LINK a link of the spec: delta.sensor, ...), or ics "
                        "(the first N initial conditions); "
                        "VALUES a list 0.1,0.2,0.5, linspace(a, b, n) or logspace(a, b, n)")
    p.add_argument("--simulate", action="store_true", help="also simulate every point against its certificate")
    p.add_argument("--horizon", type=float, default=None,
                   help="override the spec's horizon (only with --simulate); the metric window is the one "
                        "simulate --horizon measures")
    p.add_argument("--max-ics", type=int, default=None, metavar="N",
                   help="simulate at most N initial conditions (only with --simulate)")
    add_max_work_option(p, "a sweep (only with --simulate)")
    p.add_argument("--ics-per-task", type=int, default=None, metavar="N",
                   help="split a point's initial conditions into tasks of N (default: one task per point; only "
                        "with --simulate)")
    p.add_argument("--out", metavar="PATH", help="write the table: .parquet, .csv, or '-' (CSV to stdout)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="worker processes (default: all cores; 1: serially in this process)")
    dask = p.add_mutually_exclusive_group()
    dask.add_argument("--dask-scheduler", metavar="ADDRESS", help="run the points on the Dask cluster at ADDRESS")
    dask.add_argument("--dask-local", type=int, default=None, metavar="N",
                      help="run the points on a local Dask cluster of N worker processes")
    p.add_argument("--dask-timeout", type=float, default=None, metavar="S",
                   help=f"give up (exit 2) when the Dask scheduler does not answer, or the cluster has no worker, "
                        f"for S seconds (default {DEFAULT_TIMEOUT:g}); only with --dask-scheduler or --dask-local")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    p.set_defaults(run=run)


def _check(args: argparse.Namespace) -> None:
    if args.spec == "-":
        raise SpecError("is '-'", path="SPEC", expected="a spec file (every point is read from it again)")
    for option in ("jobs", "max_ics", "ics_per_task", "dask_local"):
        value = getattr(args, option)
        if value is not None and value < 1:
            raise SpecError("must be >= 1", path="--" + option.replace("_", "-"), found=value)
    if args.horizon is not None and not (math.isfinite(args.horizon) and args.horizon > 0):
        raise SpecError("must be positive", path="--horizon", found=args.horizon)
    if not args.simulate:  # certifying a point does not read them
        refuse_options([("--horizon", args.horizon), ("--max-ics", args.max_ics),
                        ("--ics-per-task", args.ics_per_task), ("--max-work", args.max_work)],
                       "applies only with --simulate",
                       "--simulate, or none of --horizon, --max-ics, --ics-per-task, --max-work")
    max_work(args)
    dask = args.dask_scheduler is not None or args.dask_local is not None
    if dask and args.jobs is not None:
        raise SpecError("is given with a Dask cluster", path="--jobs", expected="--jobs for local runs only")
    if args.dask_timeout is not None and not (math.isfinite(args.dask_timeout) and args.dask_timeout > 0):
        raise SpecError("must be positive", path="--dask-timeout", found=args.dask_timeout, expected="seconds")
    if not dask:
        refuse_options([("--dask-timeout", args.dask_timeout)], "applies only with a Dask cluster",
                       "--dask-scheduler ADDRESS or --dask-local N")
    check_output(args.out, "--out")
    check_stdio(("--out", args.out))
    if args.out is not None and args.out != "-" and not args.out.lower().endswith((".parquet", ".csv")):
        raise SpecError("has an unknown suffix", path="--out", found=args.out,
                        expected="a .parquet or .csv file, or '-' (CSV to stdout)")
    _require_extras(args)


def _require_extras(args: argparse.Namespace) -> None:
    """Every optional package this sweep will need, imported now, before any point runs
    (a MissingDependency, exit 2, with the pip line; issue 24.3)."""
    from .._optional import require

    require("pandas", "sweep", "spikecert sweep (its table)")
    if args.out is not None and args.out.lower().endswith(".parquet"):
        require("pyarrow.parquet", "sweep", f"--out {args.out}")
    if args.dask_scheduler is not None or args.dask_local:
        require("distributed", "sweep", "--dask-scheduler" if args.dask_scheduler is not None else "--dask-local")
    if args.dask_scheduler is not None:
        from ..sweep.cluster import check_address

        check_address(args.dask_scheduler)


def _dask_executor(args: argparse.Namespace, stack: Any) -> tuple[Any, Any]:
    """The executor of ``--dask-scheduler`` / ``--dask-local`` and its watchdog (both
    None: local), the client and cluster closed by ``stack``; every worker warms the
    kernels first."""
    if args.dask_scheduler is None and args.dask_local is None:
        return None, None
    from ..sweep.cluster import WorkerWatch, connect
    from ..sweep.run import warm_worker

    timeout = DEFAULT_TIMEOUT if args.dask_timeout is None else args.dask_timeout
    client = connect(stack, address=args.dask_scheduler, local_workers=args.dask_local, timeout=timeout)
    if args.simulate:
        client.run(warm_worker, True)
    option = "--dask-scheduler" if args.dask_scheduler is not None else "--dask-local"
    return client.get_executor(), WorkerWatch(client, timeout, option=option)


def run(args: argparse.Namespace) -> int:
    from contextlib import ExitStack

    from ..sweep.results import write_sweep
    from ..sweep.run import plan, run_plan

    _check(args)
    p = plan(args.spec, args.grid, simulate=args.simulate, horizon=args.horizon, max_ics=args.max_ics,
             ics_per_task=args.ics_per_task, max_work=max_work(args))
    with ExitStack() as stack:
        executor, watchdog = _dask_executor(args, stack)
        with progress_reporter(args.quiet, f"sweeping {len(p.points)} points", total=len(p.tasks)) as (advance, _d):
            df = run_plan(p, jobs=args.jobs if args.jobs is not None else os.cpu_count(), executor=executor,
                          progress=advance, watchdog=watchdog)
    if args.out is not None:
        write_sweep(df, args.out)
    failed = sorted(set(df.loc[df["error"] != "", "point"].tolist()))
    if not args.quiet:
        print(banner("sweep", args.spec), file=human_stream(args.out))
        render(df, p.metadata, file=human_stream(args.out))
    for k in failed:
        message = df.loc[df["point"] == k, "error"].iloc[0]
        print(f"spikecert sweep: point {k} failed: {message}", file=sys.stderr)
    return EXIT_FAIL if failed else EXIT_OK


def _num(x: Any, fmt: str = ".4g") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def render(df: Any, metadata: dict, file: Any = None) -> None:
    """Print the summary table (the first :data:`MAX_TABLE_ROWS` rows) and the counts."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = Console(file=file or sys.stdout, width=150)
    axes = [a["name"] for a in metadata["axes"]]
    simulate = bool(metadata["simulate"])
    table = Table(title=f"spikecert sweep: {escape(str(metadata['spec']))}")
    columns = ["point", *axes, "case", "verdict", "ultimate bound", "failed checks"]
    columns += ["worst window max", "conservatism", "validation"] if simulate else []
    for col in [*columns, "error"]:
        table.add_column(escape(col))
    for row in df.head(MAX_TABLE_ROWS).itertuples(index=False):
        r = dict(zip(df.columns, row))
        cells = [str(r["point"]), *(_num(r[a]) for a in axes), escape(r["case"]), r["verdict"],
                 _num(r["ultimate_bound"]), escape(r["failed_checks"])]
        if simulate:
            cells += [_num(r["worst_window_max"]), _num(r["conservatism"], ".3g"), r["validation"]]
        cells.append(escape(r["error"][:60]))
        table.add_row(*cells)
    console.print(table)
    if len(df) > MAX_TABLE_ROWS:
        console.print(f"... {len(df) - MAX_TABLE_ROWS} more rows (--out writes them all)")
    ok = df[df["error"] == ""]
    n_points = int(df["point"].nunique())
    n_failed = n_points - int(ok["point"].nunique())
    certified = int(ok.groupby("point")["verdict"].first().eq("certified").sum()) if len(ok) else 0
    line = f"{n_points} points: {certified} certified with bounds, {n_failed} failed"
    if simulate and len(ok):
        line += f"; {int((ok['validation'] == 'unsound').sum())} unsound cases"
    console.print(line)
