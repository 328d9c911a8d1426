"""``spikecert design SPEC --out DESIGNED.toml``: thresholds, decoder and controller for
the precision target of the spec's [design] table, with the fewest spikes (issue 11).

The numerical stack is imported when the command runs, not when the parser is built.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import SpecError
from . import EXIT_FAIL, EXIT_OK
from ._common import SPEC_HELP, STDIO, banner, check_output, check_stdio, progress_reporter, write_json, write_text

if TYPE_CHECKING:  # pragma: no cover
    from ..synthesis.core import Design

__all__ = ["add_parser", "run", "render"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("design", help="choose thresholds, decoder and controller for a precision target",
                       description="Read the spec's [design] table (target, objective, freedom) and find the "
                                   "thresholds (and, where free, decoder poles and controller pole scales) that "
                                   "meet the certified target with the fewest spikes per second; write the "
                                   "chosen design as a spec that `spikecert certify` certifies on its own, and "
                                   "print the Pareto front (certified bound against certified and measured "
                                   "spike rate) and the saving against the spec's own thresholds.")
    p.add_argument("spec", help=SPEC_HELP + ", with a [design] table")
    p.add_argument("--out", required=True, metavar="DESIGNED.toml", help="the designed spec to write ('-' = stdout)")
    p.add_argument("--json", metavar="PATH", help="write the design JSON (front, savings) to PATH ('-' = stdout)")
    p.add_argument("--report", metavar="HTML", help="write the design report page to HTML ('-' = stdout)")
    p.add_argument("--simulate", action="store_true",
                   help="simulate the chosen design, the reference and the front: measured spike rates and the "
                        "envelope check")
    p.add_argument("--budget", type=int, default=None, metavar="N",
                   help="decoder/controller candidates to score (default: design.budget, else 40)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="search seed (default 0)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="simulation threads (default: all cores)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress, no table (exit code only); no table either when an output is '-'")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..synthesis import design, designed_spec_text

    check_stdio(("--out", args.out), ("--json", args.json), ("--report", args.report))
    _distinct_files(args)
    check_output(args.out, "--out")
    check_output(args.json, "--json")
    check_output(args.report, "--report")
    if args.budget is not None and args.budget < 1:
        raise SpecError("must be >= 1", path="--budget", found=args.budget)
    if args.seed < 0:
        raise SpecError("must be >= 0", path="--seed", found=args.seed)
    if args.workers is not None and args.workers < 1:
        raise SpecError("must be >= 1", path="--workers", found=args.workers)
    with progress_reporter(args.quiet, "designing") as (advance, describe):
        result = design(args.spec, budget=args.budget, seed=args.seed, simulate=args.simulate,
                        workers=args.workers, progress=advance, describe=describe)
    text = designed_spec_text(result, json_spec=args.out != STDIO and Path(args.out).suffix.lower() == ".json")
    doc = result.to_dict()
    if args.report:
        from ..reports.design import render_design_report

        write_text(args.report, render_design_report(doc))
    write_text(args.out, text)
    write_json(args.json, doc)
    if not args.quiet and STDIO not in (args.out, args.json, args.report):  # stdout carries only the document
        print(banner("design", args.spec))
        render(result, out=args.out)
    m = result.measured.get("chosen")
    if m is not None and m.envelope_violations:
        print(f"spikecert design: SOUNDNESS BUG: the designed loop left its certified envelope in "
              f"{m.envelope_violations} trajectories; please report it with the spec", file=sys.stderr)
    return EXIT_OK if result.ok else EXIT_FAIL


def _distinct_files(args: argparse.Namespace) -> None:
    """--out, --json and --report name different files, none of them the spec."""
    seen: dict[Path, str] = {} if args.spec == STDIO else {Path(args.spec).resolve(): "the spec"}
    for option, target in (("--out", args.out), ("--json", args.json), ("--report", args.report)):
        if target is None or target == STDIO:
            continue
        where = Path(target).resolve()
        if where in seen:
            raise SpecError(f"is {seen[where]} ({target})", path=option,
                            expected="a file of its own (the spec and every output are kept apart)")
        seen[where] = f"the file of {option}"


def _num(x, digits: int = 4) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def render(result: Design, file=None, out: str | None = None) -> None:
    """Print the chosen design, the front and the saving (rich)."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = Console(file=file or sys.stdout, width=150)
    p = result.problem
    weighted = "weighted " if not all(w == 1 for w in p.weights) else ""
    console.print(escape(f"spikecert design: {result.name}: target {p.target.text()}, objective {p.objective}"
                         + (f" (channel weights {p.weights.tolist()})" if weighted else "")))
    table = Table(title="Pareto front: the optimum per target (convex model, then certify's own bounds)")
    for col in ("structure", "target", "certified limsup |x_p|", "certified / target",
                f"certified {weighted}spikes/s, steady state", f"measured {weighted}spikes/s, whole run",
                "thresholds"):
        table.add_column(col, justify="left" if col in ("structure", "thresholds") else "right")
    for f in result.front:
        if f.point is None:
            table.add_row(f.structure, _num(f.target), "-", "-", "-", "-", "out of reach (see the JSON)")
            continue
        table.add_row(f.structure, _num(f.target), _num(f.point.ultimate), _num(f.point.use, 3), _num(f.point.rate),
                      "not simulated" if f.measured is None else _num(f.measured.rate),
                      escape(_thresholds(f.point.thresholds)))
    console.print(table)
    console.print(escape("certified / target: the largest ratio of a certified value to the target's bound on it "
                         "(<= 1: met). Certified spikes/s: certify's maximal rate once the transient has decayed; "
                         "measured: spikes over the whole simulated horizon, transient included (up to 8 initial "
                         "conditions per front point)."))
    ch = result.chosen
    console.print(escape(f"chosen: thresholds {_thresholds(ch.thresholds)}; certified limsup |x_p| "
                         f"{_num(ch.ultimate)} (certified / target {_num(ch.use, 3)}), {_num(ch.rate)} certified "
                         f"{weighted}spikes/s"))
    if ch.entry.max_spike_rate is not None:
        console.print(escape("        certified steady-state rate per neuron [1/s]: "
                             + _thresholds(ch.entry.max_spike_rate)))
    s = result.chosen_structure
    words = [f"decoder poles {_poles(s['decoder_poles'])}"]
    words += [f"{name} poles {_poles(s[key])}" for name, key in (("state", "state_poles"),
                                                                  ("observer", "observer_poles")) if s.get(key)]
    console.print(escape("        " + ", ".join(words)))
    if result.reference is None:
        console.print("saving: none of the spec's thresholds meets the target, so there is no reference design")
    else:
        th, ref = result.reference
        line = (f"reference (the spec's design at Delta = {th.text()}): {_num(ref.rate)} certified spikes/s; "
                f"saving {_num(result.saving_certified, 3)}x certified")
        mref, mnew = result.measured.get("reference"), result.measured.get("chosen")
        if mref is not None and mnew is not None:
            line += (f", measured {_num(mref.rate)} -> {_num(mnew.rate)} spikes/s "
                     f"({_num(result.saving_measured, 3)}x)")
        else:
            line += " (measured: run with --simulate)"
        console.print(escape(line))
    _render_tradeoff(console, result)
    m = result.measured.get("chosen")
    if m is not None:
        console.print(f"simulated: {m.initial_conditions} initial conditions, {m.envelope_violations} envelope "
                      f"violations, window max |x_p| {_num(m.window_max)} (certified limsup {_num(ch.ultimate)})")
        if ch.ultimate is not None and m.window_max > ch.ultimate:
            console.print("[yellow]note[/]: the window max is above the certified limsup: the designed loop has "
                          "not settled by the metric window (the envelope allows it; a transient target, "
                          "design.target.transient, or a narrower pole range makes the design settle sooner)")
    sr = result.search
    console.print(f"search: {_count(sr['scored'], 'structure')} scored, {sr['in_reach']} in reach of the target, "
                  f"{sr['exact']} given the exact stage; {result.wall_time_s:.1f} s")
    verdict = "[bold green]DESIGNED[/]" if result.ok else "[bold red]NOT DESIGNED[/]"
    console.print(f"{verdict}: certify: {'certified' if result.certificate.certified else 'not certified'}"
                  + (escape(f"; written to {out}") if out else ""))


def _render_tradeoff(console, result: Design) -> None:
    """The trade-off table: the spec's design against the designed loop, quantity by
    quantity, with which is better, and one line naming what the design gave up."""
    from rich.markup import escape
    from rich.table import Table

    trade = result.tradeoff
    if trade is None:
        console.print("trade-off: the spec's own loop has no design meeting the target to compare with")
        return
    table = Table(title=escape(f"trade-off: {trade.label} against the designed loop"))
    for col in ("quantity", "spec's design", "designed", "better"):
        table.add_column(col, justify="left" if col in ("quantity", "better") else "right")
    missing = {"measured_rate": "not simulated", "window_max": "not simulated"}
    for r in trade.rows:
        absent = missing.get(r.quantity, "-")
        table.add_row(escape(r.name), absent if r.spec is None else _num(r.spec),
                      absent if r.designed is None else _num(r.designed),
                      {"designed": "designed", "spec": "spec's design", "equal": "equal"}.get(r.better or "", "-"))
    console.print(table)
    worse = [r.name for r in trade.rows if r.better == "spec"]
    better = [r.name for r in trade.rows if r.better == "designed"]
    console.print(escape("the designed loop is better on: " + (", ".join(better) or "nothing") + "; worse on: "
                         + (", ".join(worse) or "nothing")
                         + ("" if result.measured.get("chosen") is not None else
                            " (measured figures: run with --simulate)")))


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _poles(values) -> str:
    """Poles with their signs, a complex one as re +- im j: ``[-12.3, -40.1]``."""
    def one(v) -> str:
        z = complex(v["re"], v["im"]) if isinstance(v, dict) else complex(v)
        return f"{z.real:.4g}" if z.imag == 0 else f"{z.real:.4g}{'+' if z.imag > 0 else '-'}{abs(z.imag):.4g}j"

    return "[" + ", ".join(one(v) for v in values) + "]"


def _thresholds(th) -> str:
    """Per-neuron values (thresholds, rates) to 4 digits, n_y x 2."""
    import numpy as np

    arr = np.asarray(th, float).reshape(-1, 2)
    if np.all(arr == arr.flat[0]):
        return f"{arr.flat[0]:.4g}"
    return "[" + ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in arr) + "]"
