"""The first run of ``spikecert simulate``: kernels compiled (cold cache) or loaded (warm).

Run from the repository root::

    .venv/bin/python benchmarks/bench_first_run.py            # both parts
    .venv/bin/python benchmarks/bench_first_run.py --rounds 2
    .venv/bin/python benchmarks/bench_first_run.py --write    # also its block of RESULTS.md

1. ``spikecert simulate examples/cart_pendulum.toml --max-ics 4 --horizon 2`` in a fresh
   process with an empty user cache (``XDG_CACHE_HOME`` a new temporary directory: cold,
   the kernels compile), then twice more with that cache (warm).
2. Compilation overlapped with certify (what ``simulate`` and ``report`` do when the cache
   is cold): ``warmup()`` then ``certify()`` one after the other, against ``warmup()`` in a
   thread while ``certify()`` runs, each in a fresh process with an empty cache.

Every figure is the wall time of one fresh process: the compile takes tens of seconds
(minutes on a loaded machine), so the rounds are few; the load average is printed with
each.  For a read-only install, build a wheel, install it in a new venv and ``chmod -R
a-w`` its site-packages before part 1 (benchmarks/RESULTS.md, "First run").
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _markers import Report, write_block  # benchmarks/ is this script's directory

ROOT = Path(__file__).resolve().parent.parent
SPEC = "examples/cart_pendulum.toml"

OVERLAP = """
import sys, threading, time
from spikecert.certify import certify
from spikecert.simulate import warmup
from spikecert.spec import load_spec
study = load_spec(sys.argv[2])
t0 = time.perf_counter()
if sys.argv[1] == "sequential":
    c0 = time.perf_counter(); certify(study); tc = time.perf_counter() - c0
    tw = warmup()
else:
    box = []
    thread = threading.Thread(target=lambda: box.append(warmup()))
    thread.start()
    c0 = time.perf_counter(); certify(study); tc = time.perf_counter() - c0
    thread.join(); tw = box[0]
print(f"{tc:.2f} {tw:.2f} {time.perf_counter() - t0:.2f}")
"""


def env(cache: str) -> dict[str, str]:
    """This checkout first on the path, the user cache in ``cache``, no NUMBA_CACHE_DIR."""
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    out = dict(os.environ, PYTHONPATH=path, XDG_CACHE_HOME=cache)
    out.pop("NUMBA_CACHE_DIR", None)
    return out


def first_runs(out: Report) -> None:
    argv = [sys.executable, "-m", "spikecert", "simulate", SPEC, "--max-ics", "4", "--horizon", "2", "--quiet"]
    with tempfile.TemporaryDirectory() as cache:
        for label in ("cold", "warm", "warm"):
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            subprocess.run(argv, env=env(cache), cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
            out(f"- simulate, {label} cache: {time.perf_counter() - t0:7.2f} s wall (load {load:.2f})")


def overlap(rounds: int, out: Report) -> None:
    for _ in range(rounds):
        for mode in ("sequential", "threaded"):
            load = os.getloadavg()[0]
            with tempfile.TemporaryDirectory() as cache:
                out = subprocess.run([sys.executable, "-c", OVERLAP, mode, SPEC], env=env(cache), cwd=ROOT,
                                     check=True, capture_output=True, text=True).stdout.split()
            tc, tw, total = (float(x) for x in out)
            out(f"- {mode:<10}: certify {tc:7.2f} s, warmup {tw:7.2f} s, both {total:7.2f} s (load {load:.2f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1, help="rounds of the overlap comparison (default 1)")
    parser.add_argument("--skip-first-run", action="store_true", help="only the overlap comparison")
    parser.add_argument("--write", action="store_true",
                        help="replace this script's block of benchmarks/RESULTS.md (benchmarks/_markers.py)")
    args = parser.parse_args()
    out = Report()
    out("## First run: kernels compiled or loaded (benchmarks/bench_first_run.py)")
    out()
    out(f"- date: {dt.datetime.now().isoformat(timespec='seconds')}; python {sys.version.split()[0]}, "
        f"{os.cpu_count()} logical cores, {platform.system()} {platform.release()}; this checkout, `{SPEC}`")
    if not args.skip_first_run:
        first_runs(out)
    overlap(args.rounds, out)
    if args.write:
        write_block("bench_first_run", out.text())


if __name__ == "__main__":
    main()
