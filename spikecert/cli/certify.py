"""``spikecert certify SPEC``: run every check, print the table, write the JSON.

The numerical stack (spec loader, certify: numpy, scipy, cvxpy) is imported when the
command runs, not when the parser is built, so ``spikecert --help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from . import EXIT_FAIL, EXIT_OK
from ._common import check_deltas, check_output, progress_reporter, write_json

if TYPE_CHECKING:  # pragma: no cover
    from ..certify import Certificate

__all__ = ["add_parser", "run", "render"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("certify", help="check every assumption and compute the bounds",
                       description="Certify a spec: checks of THEORY section 3 and bounds per threshold.")
    p.add_argument("spec", help="spec file (TOML or JSON)")
    p.add_argument("--delta", type=float, action="append", metavar="D",
                   help="threshold to analyse (all neurons equal); repeatable; default: the spec's")
    p.add_argument("--json", metavar="PATH", help="write the certificate JSON to PATH ('-' = stdout)")
    p.add_argument("--quiet", action="store_true", help="no progress, no table (exit code only)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..certify import certify
    from ..spec import load_spec

    check_deltas(args.delta)
    check_output(args.json, "--json")
    study = load_spec(args.spec)
    with progress_reporter(args.quiet, "certifying") as (_advance, describe):
        cert = certify(study, deltas=args.delta, progress=describe)
    write_json(args.json, cert.to_dict())
    if not args.quiet and args.json != "-":
        render(cert)
    return EXIT_OK if cert.passed else EXIT_FAIL


def _num(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def render(cert: Certificate, file=None) -> None:
    """Print the certificate as tables (rich)."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = Console(file=file or sys.stdout, width=150)
    style = {"pass": "green", "fail": "bold red", "warn": "yellow", "skip": "dim"}
    table = Table(title=f"spikecert certificate: {cert.name}", show_lines=False)
    for col in ("check", "status", "margin", "detail"):
        table.add_column(col, overflow="fold")
    for c in cert.checks:
        table.add_row(c.id, f"[{style[c.status]}]{c.status}[/]", _num(c.margin), c.detail)
    console.print(table)
    bt = Table(title="Bounds per threshold: |x_p(t)| <= c exp(-sigma t)|X0| + b for all t (X0: deviation of "
                     "(x_p, x_f, x_c) from the target); ultimate = bound on limsup |x_p|")
    for col in ("Delta", "ultimate |x_p|", "c", "sigma", "b", "min ISI steady state [s]",
                "max rate per neuron [1/s]", "min ISI from t=0 [s]", "|y_hat_e| tight", "|y_hat_e| seed"):
        bt.add_column(col, justify="right")
    for b in cert.bounds:
        env = b.envelope
        isi = min(min(r) for r in b.min_interspike_time) if b.min_interspike_time else None
        tight = b.tight.get("y_hat_e_norm")
        isi0 = min(min(r) for r in b.dwell_time_from_t0) if b.dwell_time_from_t0 else None
        env_c, env_sigma, env_b = ("-",) * 3 if env is None else (_num(env.c), _num(env.sigma), _num(env.b))
        bt.add_row(escape("continuous" if b.threshold is None else b.threshold.text()), _num(b.ultimate_bound_xp),
                   env_c, env_sigma, env_b, _num(isi),
                   _num(1 / isi if isi else None), _num(isi0), _num(tight), _num(b.seed.get("y_hat_e_bound")))
    console.print(bt)
    colour = {"certified": "bold green", "stable_no_bounds": "bold yellow", "not_certified": "bold red"}[cert.verdict]
    failed = ", ".join(c.id for c in cert.failed())
    console.print(f"[{colour}]{cert.verdict_text}[/]" + (f"  failed: {failed}" if failed else "")
                  + f"   ({cert.wall_time_s:.2f} s, sha256 {(cert.spec_sha256 or '')[:12]})")
    if cert.verdict == "stable_no_bounds":
        console.print("The loop is practically ISS (every assumption holds), but no quantitative bound could be "
                      "certified: " + cert.check("bounds").detail, markup=False)
