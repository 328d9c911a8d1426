"""Compare certificates and simulations with the stored golden documents (issue 25), or two
directories of certificates with each other (issue 24, 7a).

Golden mode (no positional arguments), from the repository root::

    .venv/bin/python tools/compare_certificates.py            # compare, print, exit 1 on a difference
    .venv/bin/python tools/compare_certificates.py --write    # also the block of benchmarks/RESULTS.md
    .venv/bin/python tools/compare_certificates.py --update   # store the goldens anew (tests/data/golden)

Every spec of :data:`SPEC_PATTERNS` (the bundled examples, the failing and broken ones,
the tests' own specs) is certified with the default tolerances and its certificate JSON
document (:meth:`~spikecert.certify.result.Certificate.to_dict`) compared with the one
stored in ``tests/data/golden/certificates``; a spec that does not load is compared by its
error message.  The comparison (:func:`diff_documents`) walks the whole document:

- every key of every table: the same set of keys on both sides;
- every list: the same length, element by element;
- strings (ids, statuses, verdicts, details, conditions, methods, the non-finite numbers
  "inf"/"nan"), booleans, null and integers (counts, dimensions, solves): equal;
- floats (every certified number: bounds, envelopes, dwell times, margins, seeds, the
  tight constants, LMI figures, eigenvalues): ``|a - b| <= CERT_RTOL max(|a|, |b|)``, so a
  zero stays a zero.

Left out, and only these: the top-level ``wall_time_s`` (a timing) and ``versions`` (the
packages of the machine); and the ``witnesses`` block of certificate version 3 (issue 29:
what ``spikecert verify`` re-checks, the LMI solutions; version 3 is version 2 and that
block, so a version 3 document is compared as version 2 without it, :data:`WITNESS_VERSIONS`);
the same three of the single-loop certificate a network document embeds (``monolithic.certificate``).
Simulations (:data:`SIMULATED`: the bundled examples): every
case, the baseline included, from the spec's first :data:`SIM_ICS` initial conditions,
over :data:`SIM_HORIZON` s (window its last tenth), the batch summaries compared: spike
counts and the trajectory's end time equal, and the final smooth state, the window max
of |x_p| and each neuron's smallest inter-spike time within :data:`SIM_RTOL` (the state
relative to its largest component, the others relative to themselves).

Directory mode (issue 24, 7a): ``compare_certificates.py BEFORE_DIR AFTER_DIR`` compares
the figures a user reads in the certificates of two versions (one JSON per spec, written by
``spikecert certify SPEC --no-cache --quiet --json DIR/NAME.json``), naming what got looser
(exit 1) or tighter, each by more than ``--rtol``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))  # the RESULTS.md blocks (_markers)

from _markers import Report, write_block  # noqa: E402

GOLDEN = ROOT / "tests" / "data" / "golden"
#: The specs whose certificates are stored (globs relative to the repository root).
SPEC_PATTERNS = ("examples/*.toml", "examples/failing/*.toml", "examples/broken/*.toml",
                 "tests/*/specs/*.toml", "tests/*/data/*.toml", "tests/fuzz/corpus/*.toml")
#: The specs whose simulations are stored.
SIMULATED = ("examples/*.toml",)
#: Certified numbers must agree to this relative accuracy (issue 25: the generic path may
#: sum in another order, nothing else).
CERT_RTOL = 1e-12
#: Simulated states, norms and inter-spike times to this one.
SIM_RTOL = 1e-9
#: The simulations: initial conditions per spec, horizon (s).
SIM_ICS = 2
SIM_HORIZON = 1.0
#: Top-level fields of a certificate that are not compared (a timing, the machine's packages).
UNCOMPARED = ("wall_time_s", "versions")
#: Certificate versions that only add the ``witnesses`` block, and the version compared
#: in their place (the goldens were stored before witnesses existed).
WITNESS_VERSIONS = {3: 2}


def spec_paths(patterns: tuple[str, ...] = SPEC_PATTERNS) -> list[str]:
    """The specs of ``patterns``, as paths relative to the repository root, sorted (the
    network specs, which only certify reads yet, not among the simulated ones)."""
    found = {p.relative_to(ROOT).as_posix() for pat in patterns for p in ROOT.glob(pat)}
    if patterns == SIMULATED:
        found = {s for s in found if not is_network_spec(s)}
    return sorted(found)


def is_network_spec(spec: str) -> bool:
    """Whether the spec file ``spec`` (relative to the root) is a network spec (THEORY 10)."""
    import tomllib

    try:
        return "network" in tomllib.loads((ROOT / spec).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False


def golden_path(kind: str, spec: str) -> Path:
    """Where the golden ``kind`` ("certificates" or "simulations") of ``spec`` is stored."""
    return GOLDEN / kind / (spec.replace("/", ".") + ".json")


def certificate_document(spec: str, certify: Callable[[str], Any] | None = None) -> dict:
    """The certificate of ``spec`` as compared: its JSON document without
    :data:`UNCOMPARED`, or ``{"error": message}`` for a spec that does not load.
    ``certify``: what certifies the spec (default :func:`spikecert.certify.certify`; the
    tests pass their session memo of it)."""
    from spikecert.errors import SpecError

    if certify is None:
        from spikecert.certify import certify

    cwd = os.getcwd()
    os.chdir(ROOT)  # spec_path and the error messages name the spec as given, relative to the root
    try:
        if is_network_spec(spec):  # the compositional certificate of THEORY 10.2
            from spikecert.certify.network import certify_network
            from spikecert.spec.network import load_network_spec

            doc = certify_network(load_network_spec(spec)).to_dict()
            doc.pop("spikecert")  # the version that wrote it, as the certificate's "versions"
            loop = (doc.get("monolithic") or {}).get("certificate")
            if loop is not None:  # the stacked loop's single-loop certificate, compared as one
                doc["monolithic"]["certificate"] = without_witnesses(
                    {k: v for k, v in loop.items() if k not in UNCOMPARED})
        else:
            doc = certify(spec).to_dict()
    except SpecError as exc:
        return {"error": str(exc)}
    finally:
        os.chdir(cwd)
    return without_witnesses({k: v for k, v in doc.items() if k not in UNCOMPARED})


def without_witnesses(doc: dict) -> dict:
    """A certificate document of a version of :data:`WITNESS_VERSIONS` as the version it
    extends: without its ``witnesses`` block (other documents unchanged)."""
    if doc.get("version") not in WITNESS_VERSIONS:
        return doc
    return {k: v for k, v in doc.items() if k != "witnesses"} | {"version": WITNESS_VERSIONS[doc["version"]]}


def simulation_document(spec: str) -> dict:
    """The batch summaries of every case of ``spec`` (:data:`SIM_ICS`, :data:`SIM_HORIZON`)."""
    import numpy as np

    from spikecert.certify.result import jsonable
    from spikecert.simulate import simulate_batch
    from spikecert.spec import load_spec

    study = load_spec(ROOT / spec)
    sim = study.simulation
    n_p = study.loops[0].plant.n_p
    ics = np.zeros((1, n_p)) if sim is None else sim.initial_conditions[:SIM_ICS]
    x_f0 = 0.0 if sim is None else sim.x_f0
    x_c0 = 0.0 if sim is None else sim.x_c0
    runs = []
    for case in study.cases:
        batch = simulate_batch(case.loop, ics, x_f0, x_c0, horizon=SIM_HORIZON,
                               window=(0.9 * SIM_HORIZON, SIM_HORIZON), continuous=case.continuous, workers=1,
                               keep=None)
        runs.append(dict(case=case.label, spike_counts=batch.spike_counts, t_end=batch.t_end,
                         final_states=batch.final_states, window_max_norms=batch.window_max_norms,
                         min_interspike=batch.min_interspike))
    return jsonable(dict(spec=spec, initial_conditions=ics, horizon=SIM_HORIZON, cases=runs))


# --------------------------------------------------------------------------- comparison


def _number(v: Any) -> float | None:
    return float(v) if isinstance(v, float) else None


def diff_documents(golden: Any, now: Any, rtol: float = CERT_RTOL, path: str = "") -> Iterator[tuple[str, str]]:
    """(path, what differs) for every difference between two JSON documents (the rules of
    the module docstring); none when they agree."""
    if isinstance(golden, dict) and isinstance(now, dict):
        if set(golden) != set(now):
            yield path or "/", f"keys {sorted(set(golden) ^ set(now))} on one side only"
        for key in golden.keys() & now.keys():
            yield from diff_documents(golden[key], now[key], rtol, f"{path}/{key}")
    elif isinstance(golden, list) and isinstance(now, list):
        if len(golden) != len(now):
            yield path, f"{len(golden)} entries -> {len(now)}"
        for k, (a, b) in enumerate(zip(golden, now)):
            yield from diff_documents(a, b, rtol, f"{path}[{k}]")
    elif isinstance(golden, float) and isinstance(now, float):
        if abs(golden - now) > rtol * max(abs(golden), abs(now)):
            rel = abs(golden - now) / max(abs(golden), abs(now))
            yield path, f"{golden!r} -> {now!r} (relative {rel:.2e})"
    elif type(golden) is not type(now) or golden != now:
        yield path, f"{golden!r} -> {now!r}"


def largest_difference(golden: Any, now: Any) -> float:
    """The largest relative difference of the floats of two documents of one shape (0
    when every float is equal)."""
    if isinstance(golden, dict) and isinstance(now, dict):
        return max((largest_difference(golden[k], now[k]) for k in golden.keys() & now.keys()), default=0.0)
    if isinstance(golden, list) and isinstance(now, list):
        return max((largest_difference(a, b) for a, b in zip(golden, now)), default=0.0)
    a, b = _number(golden), _number(now)
    if a is None or b is None or a == b:
        return 0.0
    return abs(a - b) / max(abs(a), abs(b))


def count_numbers(doc: Any) -> int:
    """The floats of a document (what the 1e-12 comparison covers)."""
    if isinstance(doc, dict):
        return sum(count_numbers(v) for v in doc.values())
    if isinstance(doc, list):
        return sum(count_numbers(v) for v in doc)
    return 1 if isinstance(doc, float) else 0


def diff_simulations(golden: dict, now: dict, rtol: float = SIM_RTOL) -> list[tuple[str, str]]:
    """The differences of two simulation documents: settings and spike counts equal, the
    final state within ``rtol`` of its largest component, the other floats within ``rtol``."""
    out = [(p, d) for key in ("spec", "initial_conditions", "horizon")
           for p, d in diff_documents(golden[key], now[key], 0.0, f"/{key}")]
    if len(golden["cases"]) != len(now["cases"]):
        return out + [("/cases", f"{len(golden['cases'])} cases -> {len(now['cases'])}")]
    for k, (g, n) in enumerate(zip(golden["cases"], now["cases"])):
        where = f"/cases[{k}] ({g['case']})"
        out += [(where + p, d) for key in ("case", "spike_counts", "t_end")
                for p, d in diff_documents(g[key], n[key], 0.0, f"/{key}")]
        out += [(where + p, d) for key in ("window_max_norms", "min_interspike")
                for p, d in diff_documents(g[key], n[key], rtol, f"/{key}")]
        for i, (xg, xn) in enumerate(zip(g["final_states"], n["final_states"])):
            scale = max(abs(v) for v in xg + xn)
            worst = max(abs(a - b) for a, b in zip(xg, xn))
            if len(xg) != len(xn) or worst > rtol * scale:
                out.append((f"{where}/final_states[{i}]", f"differs by {worst:.3g} (largest component {scale:.3g})"))
    return out


# --------------------------------------------------------------------------- golden mode


def _store(path: Path, doc: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, separators=(",", ":"), sort_keys=True) + "\n", encoding="utf-8")


def _load(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def run_golden(update: bool, only: list[str] | None, out: Report) -> bool:
    """Certify (and simulate) every spec, compare with (or with ``update`` store) the
    goldens, report one line per spec; True when everything agrees."""
    specs = spec_paths()
    simulated = set(spec_paths(SIMULATED))
    if only:
        specs = [s for s in specs if any(o in s for o in only)]
    ok = True
    out("## Golden certificates and simulations (tools/compare_certificates.py)\n")
    out(f"Certified numbers to {CERT_RTOL:g} relative, simulations (first {SIM_ICS} initial conditions, "
        f"{SIM_HORIZON:g} s, every case) to {SIM_RTOL:g}; documents in tests/data/golden.\n")
    out("| spec | verdict | numbers compared | largest relative difference | simulation (largest difference) |")
    out("|---|---|---:|---:|---|")
    for spec in specs:
        t0 = time.perf_counter()
        doc = certificate_document(spec)
        path = golden_path("certificates", spec)
        sim_text = "-"
        if update:
            _store(path, doc)
        golden = _load(path) if path.is_file() else None
        diffs = [("/", "no golden document")] if golden is None else list(diff_documents(golden, doc))
        rel = 0.0 if golden is None else largest_difference(golden, doc)
        if spec in simulated and "error" not in doc:
            sim = simulation_document(spec)
            sim_path = golden_path("simulations", spec)
            if update:
                _store(sim_path, sim)
            sim_golden = _load(sim_path) if sim_path.is_file() else None
            sim_diffs = [("/", "no golden simulation")] if sim_golden is None else diff_simulations(sim_golden, sim)
            diffs += [("simulation" + p, d) for p, d in sim_diffs]
            sim_rel = 0.0 if sim_golden is None else largest_difference(sim_golden["cases"], sim["cases"])
            sim_text = ("same spike counts" if not sim_diffs else "DIFFERS") + f" ({sim_rel:.1e})"
        verdict = doc.get("verdict", "does not load")
        status = "" if not diffs else " **DIFFERS**"
        out(f"| {spec} | {verdict}{status} | {count_numbers(doc)} | {rel:.1e} | {sim_text} |")
        for p, d in diffs[:20]:
            out(f"|   {p} | {d} | | | |")
        if len(diffs) > 20:
            out(f"|   ... | {len(diffs) - 20} more differences | | | |")
        ok = ok and not diffs
        print(f"    ({spec}: {time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
    out("")
    out("Every certificate and simulation agrees with its golden." if ok else "**Some documents differ (above).**")
    return ok


# --------------------------------------------------------------------------- directory mode (issue 24, 7a)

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


def _figure(v):
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        return float(v)
    return float(v) if isinstance(v, (int, float)) else None


def compare(before: dict, after: dict, rtol: float) -> tuple[list[str], bool]:
    """The lines describing every changed figure of two certificates, and whether one got looser."""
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
            x0, x1 = _figure(read(b0)), _figure(read(b1))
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


def run_directories(before: Path, after: Path, rtol: float) -> int:
    any_looser = False
    for path in sorted(before.glob("*.json")):
        other = after / path.name
        if not other.is_file():
            print(f"{path.name}: no certificate after")
            any_looser = True
            continue
        lines, looser = compare(json.loads(path.read_text()), json.loads(other.read_text()), rtol)
        any_looser = any_looser or looser
        print(f"{path.name}: " + ("unchanged" if not lines else "changed"))
        for line in lines:
            print(line)
    return 1 if any_looser else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="*", type=Path, metavar="DIR",
                   help="BEFORE_DIR AFTER_DIR: compare two directories of certificates (issue 24, 7a)")
    p.add_argument("--rtol", type=float, default=CERT_RTOL, help="directory mode: relative change reported")
    p.add_argument("--update", action="store_true", help="store the goldens of the code as it is now")
    p.add_argument("--only", nargs="+", metavar="TEXT", help="only the specs whose path contains TEXT")
    p.add_argument("--write", action="store_true", help="also write the block of benchmarks/RESULTS.md")
    args = p.parse_args(argv)
    if args.dirs:
        if len(args.dirs) != 2:
            p.error("directory mode takes BEFORE_DIR AFTER_DIR")
        return run_directories(args.dirs[0], args.dirs[1], args.rtol)
    out = Report()
    ok = run_golden(args.update, args.only, out)
    if args.write:
        write_block("compare_certificates", out.text())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
