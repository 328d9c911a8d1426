"""Wall time of ``spikecert --help`` (issue 13: the CLI answers at once).

Run from the repository root::

    .venv/bin/python benchmarks/bench_cli.py             # median of 10 runs of each
    .venv/bin/python benchmarks/bench_cli.py --runs 20

Each run is a fresh interpreter (``subprocess``), timed from the parent, so the figure
includes interpreter start-up, as a user sees it.  Two ways in: ``python -m spikecert
--help`` and the console script ``spikecert --help`` installed next to the interpreter.
Also printed: the heavy packages each of ``--help`` and ``<command> --help`` imported
(none is the target) and, for reference, the bare ``python -c pass`` start-up.

The machine may be shared: the load average is printed before and after; read the
median, not the minimum or the mean.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numpy", "scipy", "cvxpy", "numba", "control", "pandas", "matplotlib")
COMMANDS = ("certify", "simulate", "falsify", "design", "report", "check")


def env() -> dict[str, str]:
    """This checkout first on the path (an editable install elsewhere would win otherwise)."""
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return dict(os.environ, PYTHONPATH=path)


def median_wall(argv: list[str], runs: int) -> float:
    """Median wall time (s) of ``argv`` over ``runs`` fresh processes."""
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(argv, env=env(), cwd=ROOT, check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def heavy_imported(args: list[str]) -> list[str]:
    """The packages of :data:`HEAVY` that ``python -X importtime -m spikecert *args`` imports."""
    res = subprocess.run([sys.executable, "-X", "importtime", "-m", "spikecert", *args], env=env(), cwd=ROOT,
                         capture_output=True, text=True, check=True)
    imported = {line.split("|")[-1].strip().split(".")[0] for line in res.stderr.splitlines()
                if line.startswith("import time:")}
    return sorted(imported & set(HEAVY))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="runs per figure (default 10)")
    args = parser.parse_args()
    script = Path(sys.executable).parent / "spikecert"
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} logical cores, "
          f"load before {os.getloadavg()[0]:.2f}")
    rows = [("python -c pass (interpreter start-up)", [sys.executable, "-c", "pass"]),
            ("python -m spikecert --help", [sys.executable, "-m", "spikecert", "--help"])]
    if script.is_file():
        rows.append(("spikecert --help (console script)", [str(script), "--help"]))
    else:
        print(f"{script}: no console script (pip install -e .); skipped")
    for label, argv in rows:
        print(f"{label:<42} median {median_wall(argv, args.runs):.3f} s over {args.runs} runs")
    for argv in (["--help"], *([name, "--help"] for name in COMMANDS)):
        heavy = heavy_imported(argv)
        print(f"spikecert {' '.join(argv):<20} imports: {', '.join(heavy) or 'none of ' + ', '.join(HEAVY)}")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
