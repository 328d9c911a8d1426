"""Benchmark of ``spikecert falsify`` on both bundled examples (issue 10): how long it takes
with the default budget, and the interval [attained, certified] of every claim.

Run from the repository root::

    .venv/bin/python benchmarks/bench_falsify.py            # print the tables
    .venv/bin/python benchmarks/bench_falsify.py --write    # also its block of benchmarks/FALSIFY.md

Each example is certified, then falsified (``--budget`` simulations per claim and case,
``--workers`` threads, seed 0).  Reported per case and claim: attained, certified, the gap
(certified / attained; dwell time: attained / certified) against the issue's targets
(ultimate bound gap <= 3, envelope gap <= 5 after t = 1, dwell time certified / attained
>= 0.1, i.e. gap <= 10), and wall and CPU time of the falsify call.  The machine is
shared: the load average is printed.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _markers import write_block  # noqa: E402  (benchmarks/ is this script's directory)

from spikecert.certify import certify  # noqa: E402
from spikecert.falsify import DEFAULT_BUDGET, falsify  # noqa: E402
from spikecert.simulate import warmup  # noqa: E402
from spikecert.spec import load_spec  # noqa: E402

EXAMPLES = [ROOT / "examples" / "single_link_manipulator.toml", ROOT / "examples" / "cart_pendulum.toml"]
TARGET = {"ultimate_bound": 3.0, "envelope": 5.0, "dwell_time": 10.0}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=int, default=DEFAULT_BUDGET)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--write", action="store_true",
                        help="replace this script's block of benchmarks/FALSIFY.md (benchmarks/_markers.py)")
    args = parser.parse_args()
    warmup()
    lines = ["## `spikecert falsify` on the bundled examples (benchmarks/bench_falsify.py)", "",
             f"- date: {dt.datetime.now().isoformat(timespec='seconds')}",
             f"- machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores, python "
             f"{platform.python_version()}; load average at start {os.getloadavg()[0]:.2f} (shared machine)",
             f"- budget {args.budget} simulations per claim and case, {args.workers} workers, seed 0", ""]
    for spec in EXAMPLES:
        study = load_spec(spec)
        cert = certify(study)
        t0, c0 = time.perf_counter(), time.process_time()
        doc = falsify(study, cert, budget=args.budget, workers=args.workers, seed=0)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        lines += [f"### {spec.name}: {wall:.1f} s wall, {cpu:.1f} s CPU, "
                  f"{sum(c.evaluations for c in doc.cases)} simulations (+ long reruns)", "",
                  "| case | claim | attained | certified | gap | target | met |", "|---|---|---:|---:|---:|---:|---|"]
        for case in doc.cases:
            for cl in case.claims:
                if cl.attained is None:
                    continue
                gap = cl.gap
                lines.append(f"| {case.label} | {cl.claim} | {cl.attained:.4g} | {cl.certified:.4g} | {gap:.3g} | "
                             f"<= {TARGET[cl.claim]:g} | {'yes' if gap <= TARGET[cl.claim] else 'no'} |")
        lines += ["", f"Beaten claims: {len(doc.beaten)}.", ""]
    text = "\n".join(lines)
    print(text)
    if args.write:
        write_block("bench_falsify", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
