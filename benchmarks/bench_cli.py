"""Wall time of ``spikecert --help`` and of the commands a user runs first (issue 13).

Run from the repository root::

    .venv/bin/python benchmarks/bench_cli.py             # median of 10 runs of each --help
    .venv/bin/python benchmarks/bench_cli.py --runs 20 --help-only
    .venv/bin/python benchmarks/bench_cli.py --write     # also its block of RESULTS.md

Each run is a fresh interpreter (``subprocess``), timed from the parent, so the figure
includes interpreter start-up, as a user sees it.  Two ways in: ``python -m spikecert
--help`` and the console script ``spikecert --help`` installed next to the interpreter.
Also printed: the heavy packages each of ``--help`` and ``<command> --help`` imported
(none is the target) and, for reference, the bare ``python -c pass`` start-up.  Then
(unless ``--help-only``) the wall time of each of :data:`TIMED` (``--slow-runs`` runs):
certify of both examples without the cache, a warm simulate of the reference example
(its certificate from the cache, its kernels compiled), and ``check examples`` on one and
on two processes.

The machine may be shared: the load average is printed before and after; read the
median, not the minimum or the mean.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _markers import Report, write_block  # benchmarks/ is this script's directory

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numpy", "scipy", "cvxpy", "numba", "control", "pandas", "matplotlib")
COMMANDS = ("certify", "simulate", "falsify", "design", "report", "check", "sweep", "examples")
# The commands timed after --help: (arguments of spikecert, target wall time of issue 13 or None).
TIMED = (
    (["certify", "examples/cart_pendulum.toml", "--no-cache", "--quiet"], 0.7),
    (["certify", "examples/single_link_manipulator.toml", "--no-cache", "--quiet"], 2.0),
    (["simulate", "examples/single_link_manipulator.toml", "--quiet"], 5.0),  # warm: cache filled first
    (["check", "examples", "--quiet", "--jobs", "1"], None),
    (["check", "examples", "--quiet", "--jobs", "2"], None),
)


def env() -> dict[str, str]:
    """This checkout first on the path (an editable install elsewhere would win otherwise)."""
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return dict(os.environ, PYTHONPATH=path)


def walls(argv: list[str], runs: int, environ: dict[str, str] | None = None) -> list[float]:
    """Wall times (s) of ``argv`` in ``runs`` fresh processes (any exit code: check exits 1
    on the failing examples)."""
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(argv, env=environ or env(), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return times


def median_wall(argv: list[str], runs: int) -> float:
    """Median wall time (s) of ``argv`` over ``runs`` fresh processes."""
    return statistics.median(walls(argv, runs))


def heavy_imported(args: list[str]) -> list[str]:
    """The packages of :data:`HEAVY` that ``python -X importtime -m spikecert *args`` imports."""
    res = subprocess.run([sys.executable, "-X", "importtime", "-m", "spikecert", *args], env=env(), cwd=ROOT,
                         capture_output=True, text=True, check=True)
    imported = {line.split("|")[-1].strip().split(".")[0] for line in res.stderr.splitlines()
                if line.startswith("import time:")}
    return sorted(imported & set(HEAVY))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="runs per --help figure (default 10)")
    parser.add_argument("--slow-runs", type=int, default=3, help="runs per timed command (default 3)")
    parser.add_argument("--help-only", action="store_true", help="time --help only")
    parser.add_argument("--write", action="store_true",
                        help="replace this script's block of benchmarks/RESULTS.md (benchmarks/_markers.py)")
    args = parser.parse_args()
    script = Path(sys.executable).parent / "spikecert"
    out = Report()
    out("## Start-up and first commands (benchmarks/bench_cli.py)")
    out()
    out(f"- date: {dt.datetime.now().isoformat(timespec='seconds')}; python {sys.version.split()[0]}, "
        f"{os.cpu_count()} logical cores, {platform.system()} {platform.release()}; load average at start "
        f"{os.getloadavg()[0]:.2f}")
    out()
    out("| command | median wall (s) | runs | target |")
    out("|---|---:|---:|---:|")
    rows = [("`python -c pass` (interpreter start-up)", [sys.executable, "-c", "pass"], None),
            ("`python -m spikecert --help`", [sys.executable, "-m", "spikecert", "--help"], 0.3)]
    if script.is_file():
        rows.append(("`spikecert --help` (console script)", [str(script), "--help"], 0.3))
    else:
        print(f"{script}: no console script (pip install -e .); skipped")
    for label, argv, target in rows:
        out(f"| {label} | {median_wall(argv, args.runs):.3f} | {args.runs} | {_target(target)} |")
    out()
    for argv in (["--help"], *([name, "--help"] for name in COMMANDS)):
        heavy = heavy_imported(argv)
        out(f"- `spikecert {' '.join(argv)}` imports {', '.join(heavy) or 'none of ' + ', '.join(HEAVY)}")
    if not args.help_only:
        out()
        out("| command | wall (s), each run | target |")
        out("|---|---:|---:|")
        with tempfile.TemporaryDirectory() as cache:
            environ = dict(env(), SPIKECERT_CACHE_DIR=cache)  # certify --no-cache stores nothing in it
            for argv, target in TIMED:
                if argv[0] == "simulate":  # warm: the certificate cached and the kernels compiled
                    subprocess.run([sys.executable, "-m", "spikecert", *argv, "--max-ics", "1", "--horizon", "0.1"],
                                   env=environ, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                times = walls([sys.executable, "-m", "spikecert", *argv], args.slow_runs, environ)
                out(f"| `spikecert {' '.join(argv)}` | {' / '.join(f'{t:.2f}' for t in times)} | {_target(target)} |")
    out()
    out(f"Load average at the end: {os.getloadavg()[0]:.2f}")
    if args.write:
        write_block("bench_cli", out.text())


def _target(seconds: float | None) -> str:
    return "-" if seconds is None else f"<= {seconds:g} s"


if __name__ == "__main__":
    main()
