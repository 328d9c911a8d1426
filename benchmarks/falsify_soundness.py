"""Offline soundness campaign of issue 10: falsify thousands of random certified LTI loops
and record the worst attained / certified ratio of every claim (it must stay below 1).

Run from the repository root::

    .venv/bin/python benchmarks/falsify_soundness.py --loops 2000            # print the summary
    .venv/bin/python benchmarks/falsify_soundness.py --loops 2000 --write    # and its block of FALSIFY_SOUNDNESS.md
    .venv/bin/python benchmarks/falsify_soundness.py --first 3000 --out /tmp/part.md   # a campaign in parts

Loops come from :func:`spikecert.falsify.randomized.random_study` (seeds 0 .. loops - 1:
1-3 plant states, 1-2 encoded outputs, observer-based controllers, noise zero / known
sinusoid / known only by a bound, disturbance known only by a bound, sensor offsets; and
lightly damped oscillators under weak feedback).  Each is certified; the certified ones
are falsified (``--budget`` simulations per claim and case, horizon ``--horizon`` or the
loop's own when longer, long runs three times as long).  Ratios, per claim:

- ultimate bound: attained / (certified + allowance), the allowance being the transient the
  certified envelope still permits at the start of the measuring window;
- envelope: max |x_p(t)| / envelope(t) found;
- dwell time: certified / smallest measured inter-spike time.

A ratio above 1 is a soundness bug: the loop's seed is printed (reproduce it with
``random_study(seed)``).  The machine is shared: wall time and the load average are printed.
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
from spikecert.falsify import falsify  # noqa: E402
from spikecert.falsify.randomized import random_study  # noqa: E402


def ratio(claim) -> float | None:
    a, c = claim.attained, claim.certified
    if a is None or c is None:
        return None
    if claim.claim == "dwell_time":
        return c / a if a > 0 else float("inf")
    den = c + claim.allowance
    return a / den if den > 0 else (0.0 if a == 0 else float("inf"))


def summary(args, counts: dict, worst: dict, beaten: list[str], wall: float, load0) -> str:
    lines = [
        "## Falsification soundness campaign (benchmarks/falsify_soundness.py)",
        "",
        f"- date: {dt.datetime.now().isoformat(timespec='seconds')}",
        f"- machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores, "
        f"python {platform.python_version()}; load average at start {load0[0]:.2f}, now {os.getloadavg()[0]:.2f} "
        "(shared machine)",
        f"- command: `{' '.join(sys.argv)}`",
        f"- loops drawn: {counts['loops']} (seeds {args.first}..{args.first + counts['loops'] - 1}), certified with "
        f"bounds: {counts['certified']}; claims measured: {counts['claims']}; budget {args.budget} per claim and "
        f"case, horizon {args.horizon:g} s or the loop's own when longer (long runs 3x); wall {wall:.0f} s",
        f"- claims beaten (soundness bugs): **{counts['beaten']}**",
        "",
        "| claim | worst attained / certified | loop |",
        "|---|---:|---|",
    ]
    for key in sorted(worst):
        r, seed, desc = worst[key]
        lines.append(f"| {key} | {r:.9f} | {desc} |")
    lines += [""] + [f"- {b}" for b in beaten]
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--loops", type=int, default=200)
    parser.add_argument("--first", type=int, default=0, help="first seed")
    parser.add_argument("--budget", type=int, default=6)
    parser.add_argument("--horizon", type=float, default=8.0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--write", action="store_true",
                        help="replace this script's block of benchmarks/FALSIFY_SOUNDNESS.md with the summary "
                             "(every 50 loops; benchmarks/_markers.py)")
    parser.add_argument("--out", help="write the summary to this file instead (every 50 loops), e.g. one part of "
                                      "a campaign run in several processes")
    args = parser.parse_args()
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    worst: dict[str, tuple[float, int, str]] = {}
    counts = dict(loops=0, certified=0, claims=0, beaten=0)
    beaten: list[str] = []
    text = ""
    for seed in range(args.first, args.first + args.loops):
        study, desc = random_study(seed)
        counts["loops"] += 1
        cert = certify(study)
        cases = []
        if cert.passed:
            counts["certified"] += 1
            # A loop whose own settings ask for a longer horizon (the slow resonant family)
            # gets it: its ultimate bound is a limsup, measured after its transient.
            horizon = max(args.horizon, study.simulation.horizon)
            doc = falsify(study, cert, budget=args.budget, horizon=horizon, workers=args.workers, seed=seed)
            cases = list(doc.cases)
        for case in cases:
            for claim in case.claims:
                r = ratio(claim)
                if r is None:
                    continue
                counts["claims"] += 1
                key = f"{claim.claim} ({'baseline' if case.threshold is None else 'spiking'})"
                if key not in worst or r > worst[key][0]:
                    worst[key] = (r, seed, desc)
                if claim.beaten:
                    counts["beaten"] += 1
                    beaten.append(f"seed {seed}: {case.label} {claim.claim} attained {claim.attained:.6g} "
                                  f"certified {claim.certified:.6g} ({desc})")
        if seed % 50 == 49 or seed == args.first + args.loops - 1:
            text = summary(args, counts, worst, beaten, time.perf_counter() - t0, load0)
            print(f"{seed + 1 - args.first} loops, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
            # the summary so far: a long campaign can be stopped at any time
            if args.out:
                Path(args.out).write_text(text, encoding="utf-8")
            elif args.write:
                write_block("falsify_soundness", text)
    print(text)
    return 1 if counts["beaten"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
