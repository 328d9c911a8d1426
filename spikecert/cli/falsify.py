"""``spikecert falsify SPEC``: search the worst case of every certified claim, print
[attained, certified] per case, write the falsification JSON (issue 10).

The numerical stack is imported when the command runs, not when the parser is built.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from ..errors import SpecError
from . import EXIT_FAIL, EXIT_OK
from ._common import (
    SPEC_HELP,
    add_max_work_option,
    banner,
    bracket,
    check_deltas,
    check_output,
    max_work,
    progress_reporter,
    write_json,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..falsify import Falsification

__all__ = ["add_parser", "run", "render", "parse_box"]


# The defaults of spikecert.falsify.core, repeated here so that building the parser imports
# no numerical package (tests/cli/test_falsify_cli.py checks they agree).
DEFAULT_BUDGET = 60
ENVELOPE_AFTER = 1.0
LONG_HORIZON_FACTOR = 3.0
SETTLED_TRANSIENT = 0.1


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("falsify", help="search the worst case of every certified bound (two-sided certificate)",
                       description="For each case, search what the certificate covers -- every full initial "
                                   "state (x_p, x_g, x_f, x_c) within the spec's largest initial deviation |X0| and "
                                   "every membrane potential in [0, threshold], and bang-bang signals on channels "
                                   "declared only by a bound -- for the trajectories that come closest to the "
                                   "certified ultimate bound, envelope and dwell time; print [attained, certified]. "
                                   "An ultimate bound measured in a window still inside the envelope's transient is "
                                   "marked 'not settled' and compared with the envelope over the window; a settled "
                                   "window max above the ultimate bound is a warning (a limsup cannot be refuted by "
                                   "a finite run: confirm with a longer --horizon). A witness beyond a certified "
                                   "finite-time value (the envelope, the envelope over the ultimate bound's window, "
                                   "the dwell time) is a soundness bug (exit 1).")
    p.add_argument("spec", help=SPEC_HELP)
    p.add_argument("--delta", type=float, action="append", metavar="D",
                   help="threshold to falsify (all neurons equal); repeatable; default: the spec's")
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET, metavar="N",
                   help=f"simulations per claim and case (default {DEFAULT_BUDGET})")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="optimiser seed (default 0)")
    p.add_argument("--horizon", type=float, default=None, metavar="T",
                   help="search horizon (default: the spec's), measured over the window simulate --horizon "
                        "measures (a window at the end of the spec's run moves with it); the ultimate bound's "
                        f"witnesses run {LONG_HORIZON_FACTOR:g} times longer")
    p.add_argument("--envelope-after", type=float, default=ENVELOPE_AFTER, metavar="T",
                   help=f"measure the envelope ratio for t >= T (default {ENVELOPE_AFTER:g} s)")
    p.add_argument("--box", metavar="LO:HI,...",
                   help="search only x_p(0), in this box (one LO:HI per plant state), with the rest of the "
                        "initial state (x_f, x_c, potentials) as the spec declares, instead of every full state "
                        "within the spec's largest initial deviation")
    p.add_argument("--no-continuous", dest="continuous", action="store_false", default=True,
                   help="skip the continuous baseline")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="threads (default: all cores)")
    p.add_argument("--json", metavar="PATH", help="write the falsification JSON to PATH ('-' = stdout)")
    add_max_work_option(p, "a search")
    p.add_argument("--quiet", action="store_true", help="no progress, no table (exit code only)")
    p.set_defaults(run=run)


def parse_box(text: str | None):
    """``--box "lo:hi,lo:hi,..."`` as an n x 2 array (None when not given)."""
    if text is None:
        return None
    import numpy as np

    rows = []
    for k, part in enumerate(text.split(",")):
        lo, sep, hi = part.partition(":")
        try:
            if not sep:
                raise ValueError
            rows.append((float(lo), float(hi)))
        except ValueError:
            raise SpecError(f"entry {k + 1} is {part.strip()!r}", path="--box",
                            expected="LO:HI pairs of numbers separated by commas, one per plant state") from None
    return np.array(rows)


def run(args: argparse.Namespace) -> int:
    from ..certify import certify
    from ..falsify import falsify
    from ..spec import load_spec

    check_deltas(args.delta)
    check_output(args.json, "--json")
    limit = max_work(args)
    if args.budget < 1:
        raise SpecError("must be >= 1", path="--budget", found=args.budget)
    if args.workers is not None and args.workers < 1:
        raise SpecError("must be >= 1", path="--workers", found=args.workers)
    if args.horizon is not None and not args.horizon > 0:
        raise SpecError("must be positive", path="--horizon", found=args.horizon)
    if not args.envelope_after >= 0:
        raise SpecError("must be >= 0", path="--envelope-after", found=args.envelope_after)
    box = parse_box(args.box)
    study = load_spec(args.spec).with_thresholds(args.delta)
    with progress_reporter(args.quiet, "certifying") as (_adv, describe):
        cert = certify(study, progress=describe)
    if not cert.certified:
        print("spikecert falsify: the spec is not certified (failed: " + ", ".join(c.id for c in cert.failed())
              + "): there is no claim to falsify", file=sys.stderr)
        return EXIT_FAIL
    from ..falsify.core import applicable_claims
    from ..simulate import SimulationOptions

    total = args.budget * sum(len(applicable_claims(c, cert.bound(c))) for c in study.cases
                              if args.continuous or not c.continuous)
    with progress_reporter(args.quiet, "falsifying", total=total) as (advance, describe):
        result = falsify(study, cert, budget=args.budget, seed=args.seed, horizon=args.horizon,
                         t_after=args.envelope_after, box=box, continuous=args.continuous, workers=args.workers,
                         options=SimulationOptions(max_work=limit), progress=advance, describe=describe)
    write_json(args.json, result.to_dict())
    if not args.quiet and args.json != "-":
        print(banner("falsify", args.spec))
        render(result)
    for case, claim in result.above_limsup:
        w = claim.witness
        window = "" if w is None else f" over the window [{w.window[0]:g}, {w.window[1]:g}]"
        print(f"spikecert falsify: warning: {case.label}: ultimate_bound: above the limsup bound in a finite window: "
              f"the window max {claim.attained:.6g}{window} is above the certified limsup bound "
              f"{claim.certified:.6g}, within the envelope over the window {_num(claim.window_envelope)} (what is "
              f"certified at those times): not a counterexample; confirm with a longer --horizon (a transient "
              f"decays, a violation persists)", file=sys.stderr)
    for case, claim in result.beaten:
        w = claim.witness
        where = "" if w is None else f" from x_p(0) = {w.x_p0.tolist()} (the full initial state is in the JSON)"
        what = ("the certified envelope over its window" if claim.claim == "ultimate_bound" else "the certified")
        print(f"spikecert falsify: SOUNDNESS BUG: {case.label}: {claim.claim} attained {claim.attained:.6g} beyond "
              f"{what} {claim.refuted_against:.6g}{where} (replay: spikecert simulate {args.spec} --replay "
              f"{args.json or 'FALSIFY.json'}); please report it with the spec", file=sys.stderr)
    return EXIT_FAIL if result.beaten else EXIT_OK


def _num(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def render(result: Falsification, file=None) -> None:
    """Print [attained, certified] per case and claim (rich)."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = Console(file=file or sys.stdout, width=150)
    table = Table(title=f"spikecert falsify: {result.name}  (budget {result.budget} per claim, seed {result.seed}, "
                        f"horizon {result.horizon:g} s, long runs {result.long_horizon:g} s)")
    for col in ("case", "claim", escape("interval"), "gap", "witness x_p(0)", "|X0|", "at", "simulations"):
        table.add_column(col, justify="right" if col not in ("case", "claim", "at") else "left", overflow="fold")
    unsettled = above = False
    for case in result.cases:
        for cl in case.claims:
            w = cl.witness
            iv = cl.interval
            gap = cl.gap
            at = "-" if w is None else f"window [{w.window[0]:g}, {w.window[1]:g}]"
            if w is not None and w.t is not None:
                at = f"t = {w.t:.4g}"
            elif w is not None and w.neuron:
                at = f"neuron {w.neuron}"
            if not cl.settled and cl.attained is not None:
                unsettled = True
                at += f"; not settled: window inside the transient (limsup <= {_num(cl.certified)} not tested)"
            elif cl.above_limsup and not cl.beaten:
                above = True
                at += (f"; above the limsup bound in a finite window (the envelope over the window allows "
                       f"{_num(cl.window_envelope)})")
            pair = "-" if iv is None else escape(bracket(_num(iv[0]), _num(iv[1]), iv[0] > iv[1]))
            x0 = cl.x0_norm
            table.add_row(escape(case.label), cl.claim, pair,
                          "-" if gap is None else (f"[bold red]{gap:.3g}[/]" if cl.beaten else
                                                   f"[yellow]{gap:.3g}[/]" if cl.above_limsup else f"{gap:.3g}"),
                          "-" if w is None else escape("[" + ", ".join(f"{v:.3g}" for v in w.x_p0) + "]"),
                          "-" if x0 is None else f"{x0:.3g}", escape(at), str(case.evaluations))
    console.print(table)
    console.print(escape("interval: where the true worst case lies, [attained, certified] for the ultimate bound and "
                         "the envelope (|x_p| at the worst time found), [certified, attained] for the dwell time; "
                         "'a > b' in its place when the witness went beyond what it is compared with; "
                         "gap: the factor between the two (1 = tight; a witness refutes the certificate only beyond "
                         "the simulator's accuracy and, for the ultimate bound, only beyond the envelope over its "
                         "window, the finite-time statement the certificate makes there: a limsup cannot be refuted "
                         "by a finite run); |X0|: the witness's initial deviation of the full state (x_p, x_g, x_f, "
                         "x_c), whose whole initial state (potentials included) is in the JSON."))
    if unsettled:
        console.print(escape("not settled: window inside the transient. The ultimate bound bounds limsup |x_p|, "
                             "but its window lies inside the transient the certified envelope allows "
                             f"(envelope(t0, |X0|) - b above {SETTLED_TRANSIENT:.0%} of the bound): there the "
                             "certificate bounds |x_p| by the envelope over the window, and the interval is "
                             "[attained, envelope over the window]. A longer --horizon settles it."))
    if above:
        console.print(escape("above the limsup bound in a finite window: a settled window's max is above the "
                             "certified ultimate bound (a bound on limsup |x_p|) but within the envelope over the "
                             "window, what the certificate states for those times: a late transient (e.g. the "
                             "noise response's own) or a violation of the limsup: no finite run proves either. "
                             "A longer --horizon tells them apart: a transient decays, a violation persists."))
    if result.beaten:
        console.print(f"[bold red]COUNTEREXAMPLE[/]: {len(result.beaten)} certified claim(s) beaten "
                      f"({result.wall_time_s:.1f} s)")
    else:
        console.print(f"[bold green]NO COUNTEREXAMPLE[/]: every certified claim held against the search "
                      f"({result.wall_time_s:.1f} s)")
