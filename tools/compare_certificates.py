"""Compare the certificates of two versions of spikecert, figure by figure (issue 24, 7a).

Certify every spec with each version first, writing one JSON per spec into a directory
(``spikecert certify SPEC --no-cache --quiet --json DIR/NAME.json``), then::

    .venv/bin/python tools/compare_certificates.py BEFORE_DIR AFTER_DIR

For every certificate present in both directories (matched by file name), and every
case of it, the figures a user reads are compared: the verdict, the ultimate bound,
the envelope's primary term (c, sigma, b), the family at t = 0 for the largest initial
deviation, the steady-state dwell time and the dwell time from t = 0 (smallest over
the neurons).  A bound is looser when it grew (a dwell time when it shrank) by more
than ``--rtol`` (relative, default 1e-12: the last bits of a float).  One line per
changed figure; the exit code is 1 when a figure got looser or a verdict changed, else 0.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

#: (name, how to read it from a bound entry, True if larger is looser)
FIGURES = (
    ("ultimate", lambda b: b.get("ultimate_bound_xp"), True),
    ("c", lambda b: (b.get("envelope") or {}).get("c"), True),
    ("sigma", lambda b: (b.get("envelope") or {}).get("sigma"), False),
    ("b", lambda b: (b.get("envelope") or {}).get("b"), True),
    ("E(0)", lambda b: _first((b.get("details") or {}).get("envelope_family", {}).get("family")), True),
    ("isi", lambda b: _smallest(b.get("min_interspike_time")), False),
    ("isi_t0", lambda b: _smallest(b.get("dwell_time_from_t0")), False),
)


def _first(values):
    return values[0] if isinstance(values, list) and values else None


def _smallest(rows):
    if not isinstance(rows, list) or not rows:
        return None
    flat = [v for row in rows for v in (row if isinstance(row, list) else [row])]
    nums = [float(v) for v in flat if isinstance(v, (int, float))]
    return min(nums) if nums else None


def _number(v):
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        return float(v)
    return float(v) if isinstance(v, (int, float)) else None


def compare(before: dict, after: dict, rtol: float) -> tuple[list[str], bool]:
    """The lines describing every changed figure, and whether one got looser."""
    lines, looser = [], False
    if before.get("verdict") != after.get("verdict"):
        lines.append(f"  verdict {before.get('verdict')} -> {after.get('verdict')}")
        looser = True
    cases_after = {b["case"]: b for b in after.get("bounds", [])}
    for b0 in before.get("bounds", []):
        b1 = cases_after.get(b0["case"])
        if b1 is None:
            lines.append(f"  {b0['case']}: missing after")
            looser = True
            continue
        for name, read, larger_is_looser in FIGURES:
            x0, x1 = _number(read(b0)), _number(read(b1))
            if x0 is None and x1 is None:
                continue
            if x0 is None or x1 is None or not (math.isfinite(x0) and math.isfinite(x1)):
                if x0 != x1:
                    lines.append(f"  {b0['case']}: {name} {x0} -> {x1}")
                    looser = looser or x1 is None
                continue
            if abs(x1 - x0) <= rtol * max(abs(x0), abs(x1)):
                continue
            worse = (x1 > x0) if larger_is_looser else (x1 < x0)
            looser = looser or worse
            lines.append(f"  {b0['case']}: {name} {x0:.6g} -> {x1:.6g} ({x1 / x0 if x0 else math.inf:.3g}x, "
                         f"{'LOOSER' if worse else 'tighter'})")
    return lines, looser


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    p.add_argument("--rtol", type=float, default=1e-12)
    args = p.parse_args(argv)
    any_looser = False
    for path in sorted(args.before.glob("*.json")):
        other = args.after / path.name
        if not other.is_file():
            print(f"{path.name}: no certificate after")
            any_looser = True
            continue
        lines, looser = compare(json.loads(path.read_text()), json.loads(other.read_text()), args.rtol)
        any_looser = any_looser or looser
        print(f"{path.name}: " + ("unchanged" if not lines else "changed"))
        for line in lines:
            print(line)
    return 1 if any_looser else 0


if __name__ == "__main__":
    sys.exit(main())
