"""Benchmark of ``spikecert design`` on both bundled design examples (issue 11): the
saving in certified and measured spikes per second against the bundled design at the
same certified bound, where it comes from (threshold allocation alone on the bundled
structure, then decoder and controller), and the wall time of each stage.

Run from the repository root::

    .venv/bin/python benchmarks/bench_design.py            # print the tables
    .venv/bin/python benchmarks/bench_design.py --write    # also its block of benchmarks/DESIGN.md

Each example's [design] table is used as written (its target is the bound the bundled
design certifies at its middle threshold), with ``--simulate``: the measured rates are
spikes of all neurons over the horizon, averaged over the spec's initial conditions
(the whole grid for the reference and the chosen design).  The machine is shared: the
load average is printed.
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

from spikecert.simulate import warmup  # noqa: E402
from spikecert.synthesis import design  # noqa: E402

EXAMPLES = [ROOT / "examples" / "cart_pendulum_design.toml", ROOT / "examples" / "single_link_manipulator_design.toml"]
AIM = 3.0  # the aim: at least 3x fewer measured spikes per second


def _f(x, digits: int = 4) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def _th(arr) -> str:
    return "[" + ", ".join(f"[{a:.3g}, {b:.3g}]" for a, b in arr) + "]"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=int, default=None, help="override the examples' design.budget")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--write", action="store_true",
                        help="replace this script's block of benchmarks/DESIGN.md (benchmarks/_markers.py)")
    args = parser.parse_args()
    warmup()
    head = ["## `spikecert design` on the bundled design examples (benchmarks/bench_design.py)", "",
            f"- date: {dt.datetime.now().isoformat(timespec='seconds')}",
            f"- machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores, python "
            f"{platform.python_version()}; load average at start {os.getloadavg()[0]:.2f} (shared machine)",
            f"- seed {args.seed}, budget {'as in each example' if args.budget is None else args.budget}, "
            "--simulate", ""]
    summary = ["| example | bundled (Delta) | certified spikes/s | measured spikes/s | designed: certified | measured "
               "| saving (certified, measured) | wall |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    alone = []
    details = []
    for spec in EXAMPLES:
        t0, c0 = time.perf_counter(), time.process_time()
        d = design(spec, budget=args.budget, seed=args.seed, simulate=True)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        p = d.problem
        summary.append(_summary_row(spec.name, d, wall))
        if d.reference is not None and d.start_allocated is not None:
            alone.append(_allocation_alone(spec.name, d))
        lines = details  # this example's section, appended in place
        lines += [f"### {spec.name}: {wall:.0f} s wall, {cpu:.0f} s CPU", "",
                  f"Target {p.target.text()}, objective {p.objective}, thresholds per {p.thresholds.share}, "
                  f"{d.search['scored']} structures scored ({d.search['in_reach']} in reach), "
                  f"{d.search['exact']} exact.", "",
                  "| design | thresholds | certified limsup abs(x_p) | certified spikes/s, steady state "
                  "| measured spikes/s, whole run (mean, max) | window max abs(x_p) | envelope violations |",
                  "|---|---|---:|---:|---:|---:|---:|"]
        rows = []
        if d.reference is not None:
            th, ref = d.reference
            rows.append((f"bundled, Delta = {th.text()}", ref, d.measured.get("reference")))
        if d.start_allocated is not None:
            rows.append(("bundled structure, thresholds allocated", d.start_allocated,
                         d.measured.get("start_allocated")))
        rows.append(("designed (structure and thresholds)", d.chosen, d.measured.get("chosen")))
        for name, pt, m in rows:
            lines.append(f"| {name} | {_th(pt.thresholds)} | {_f(pt.ultimate)} | {_f(pt.rate)} | "
                         + ("- | - | -" if m is None
                            else f"{_f(m.rate)}, {_f(m.rate_max)} | {_f(m.window_max)} | {m.envelope_violations}")
                         + " |")
        s = d.chosen_structure
        lines += ["", "Designed structure: decoder poles " + _f_list([-v for v in s["decoder_A_diagonal"]])
                  + (f", state poles {_f_list(s['state_poles'])}" if s.get("state_poles") else "")
                  + (f", observer poles {_f_list(s['observer_poles'])}" if s.get("observer_poles") else "") + ".", ""]
        meas = d.saving_measured
        lines += [f"**Saving at the same certified bound: {_f(d.saving_certified, 3)}x fewer certified spikes/s, "
                  f"{_f(meas, 3)}x fewer measured spikes/s** (aim: {AIM:g}x measured: "
                  f"{'met' if meas is not None and meas >= AIM else 'missed'}).", "",
                  "Pareto front (the optimum per target: convex model, then certify's own bounds; measured on "
                  "up to 8 initial conditions):", "",
                  "| structure | target | certified bound | certified spikes/s | measured spikes/s |",
                  "|---|---:|---:|---:|---:|"]
        for f in d.front:
            if f.point is None:
                lines.append(f"| {f.structure} | {_f(f.target)} | unreachable | - | - |")
            else:
                lines.append(f"| {f.structure} | {_f(f.target)} | {_f(f.point.ultimate)} | {_f(f.point.rate)} | "
                             f"{'-' if f.measured is None else _f(f.measured.rate)} |")
        lines += ["", "Wall time per stage (s): " + ", ".join(f"{k} {v:.1f}" for k, v in d.timings.items()), ""]
    text = "\n".join([*head, *summary, "", "Threshold allocation alone (the bundled decoder and controller): "
                      + ("; ".join(alone) or "-") + ".", "", *details])
    print(text)
    if args.write:
        write_block("bench_design", text)
    return 0


def _summary_row(name: str, d, wall: float) -> str:
    """One line of the summary table: the bundled design against the designed one."""
    target = d.problem.target.text().replace("|", "\\|")
    mnew = d.measured.get("chosen")
    if d.reference is None:
        bundled = ["-", "-", "-"]
    else:
        th, ref = d.reference
        mref = d.measured.get("reference")
        bundled = [th.text(), _f(ref.rate), "-" if mref is None else _f(mref.rate)]
    return (f"| {name}, {target} | " + " | ".join(bundled) + f" | {_f(d.chosen.rate)} | "
            f"{'-' if mnew is None else _f(mnew.rate)} | {_f(d.saving_certified, 3)}x, {_f(d.saving_measured, 3)}x "
            f"| {wall:.0f} s |")


def _allocation_alone(name: str, d) -> str:
    """The saving of the allocated thresholds on the bundled structure (certified, measured)."""
    _th, ref = d.reference
    alloc, mref, malloc = d.start_allocated, d.measured.get("reference"), d.measured.get("start_allocated")
    measured = "-" if mref is None or malloc is None else f"{mref.rate / malloc.rate:.3g}x"
    return f"{ref.rate / alloc.rate:.3g}x / {measured} ({name})"


def _f_list(values) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"


if __name__ == "__main__":
    raise SystemExit(main())
