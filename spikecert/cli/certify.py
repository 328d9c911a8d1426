"""``spikecert certify SPEC``: run every check, print the table, write the JSON.

The numerical stack (spec loader, certify: numpy, scipy, cvxpy) is imported when the
command runs, not when the parser is built, so ``spikecert --help`` stays fast.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING

from . import EXIT_FAIL, EXIT_OK
from ._common import (
    SPEC_HELP,
    banner,
    bracket,
    check_deltas,
    check_output,
    check_stdio,
    human_stream,
    progress_reporter,
    read_falsification,
    store_certificate,
    write_json,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..certify import Certificate

__all__ = ["add_parser", "run", "render"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("certify", help="check every assumption and compute the bounds",
                       description="Certify a spec: checks of THEORY section 3 and bounds per threshold. A "
                                   "network spec ([network], THEORY section 10) is certified compositionally "
                                   "(THEORY 10.2: agent_hurwitz, network_small_gain, per-agent bounds and dwell "
                                   "times; --json only among the outputs).")
    p.add_argument("spec", help=SPEC_HELP)
    p.add_argument("--delta", type=float, action="append", metavar="D",
                   help="threshold to analyse (all neurons equal); repeatable; default: the spec's")
    p.add_argument("--json", metavar="PATH", help="write the certificate JSON to PATH ('-' = stdout)")
    p.add_argument("--mat", metavar="PATH",
                   help="write the certificate as a MATLAB .mat file (struct 'certificate') to PATH "
                        "('-' = binary to stdout)")
    p.add_argument("--attained", metavar="FALSIFY.json",
                   help="attach what a falsify run of this spec attained: every bound is shown as the interval "
                        "[attained, certified] (and written to the JSON); a beaten bound fails ('-' = stdin)")
    p.add_argument("--no-cache", action="store_true",
                   help="do not keep the certificate in the cache that simulate and report reuse")
    p.add_argument("--verify", action="store_true",
                   help="re-check the certificate with `spikecert verify`'s checker before printing the verdict "
                        "and add the line 'rigorously verified: k of n claims' (a claim without a checker yet is "
                        "not counted); exit 1 also when the checker refutes a claim")
    p.add_argument("--quiet", action="store_true", help="no progress, no table (exit code only)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..certify import certify
    from ..spec.loader import read_spec_data, study_from_data
    from ..spec.network import is_network_spec

    check_deltas(args.delta)
    check_output(args.json, "--json")
    check_output(args.mat, "--mat")
    check_stdio(("SPEC", args.spec), ("--attained", args.attained), stream="stdin")
    check_stdio(("--json", args.json), ("--mat", args.mat))
    data, raw = read_spec_data(args.spec)
    if is_network_spec(data):
        from ._network import certify_network_spec

        return certify_network_spec(args, data)
    study = study_from_data(data, raw, args.spec)
    doc = None if args.attained is None else read_falsification(args.attained, study)
    with progress_reporter(args.quiet, "certifying") as (_advance, describe):
        cert = certify(study, deltas=args.delta, progress=describe)
    if not args.no_cache:
        store_certificate(study.with_thresholds(args.delta), cert, command="spikecert certify", quiet=args.quiet)
    beaten = []
    if doc is not None:
        from ..falsify import attach

        cert = attach(cert, doc, args.attained)
        beaten = doc.beaten
    verification = None
    if args.verify:
        from ..verify import verify

        verification = verify(study, cert, name="the certificate just computed")
    write_json(args.json, cert.to_dict())
    if args.mat is not None:
        from ..export import certificate_to_mat

        certificate_to_mat(cert, args.mat)
    if not args.quiet and "-" not in (args.json, args.mat):
        print(banner("certify", args.spec))
        render(cert)
    if verification is not None and not args.quiet:
        _print_verification(verification, human_stream(args.json, args.mat))
    for case, claim in beaten:
        print(f"spikecert certify: {args.attained}: a witness beats the certified {claim.claim} of {case.label} "
              f"({claim.attained:.6g} against {claim.refuted_against:.6g}): a soundness bug, please report it",
              file=sys.stderr)
    refuted = verification is not None and verification.counts()["failed"] > 0
    return EXIT_OK if cert.passed and not beaten and not refuted else EXIT_FAIL


def _print_verification(verification, out) -> None:
    """``rigorously verified: k of n claims`` and the claims the checker refuted, each
    with why (``spikecert verify`` prints every claim)."""
    print(verification.summary_line() + f" ({verification.wall_time_s:.2f} s; spikecert verify lists each)", file=out)
    for c in verification.claims:
        if c.status == "failed":
            print(f"REFUTED by the checker: {c.claim}: {c.detail}", file=out)


def _num(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def _bound_num(x) -> str:
    """A bound's constant: a non-finite one overflowed (it is no number)."""
    if isinstance(x, float) and not math.isfinite(x):
        return "overflow"
    return _num(x)


def render(cert: Certificate, file=None) -> None:
    """Print the certificate as tables (rich)."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from ..model.links import ROLES

    console = Console(file=file or sys.stdout, width=150)
    style = {"pass": "green", "fail": "bold red", "warn": "yellow", "skip": "dim"}
    table = Table(title=f"spikecert certificate: {cert.name}", show_lines=False)
    for col in ("check", "status", "margin", "detail"):
        table.add_column(col, overflow="fold")
    for c in cert.checks:
        table.add_row(c.id, f"[{style[c.status]}]{c.status}[/]", _num(c.margin), c.detail)
    console.print(table)
    attained = any(b.attained is not None for b in cert.bounds)
    state = "(x_p, x_g, x_f, x_c)" if cert.info.get("dims", {}).get("n_g") else "(x_p, x_f, x_c)"
    # every other spiking link's decoded spike error, by its role's name for it (u_hat_e)
    others = [r for r in ROLES.values()
              if not r.unprefixed and any(b.tight.spike_error(r.error) is not None for b in cert.bounds)]
    title = ("Bounds per threshold: |x_p(t)| <= min_k c_k exp(-sigma_k t)|X0| + b_k for all t (X0: deviation of "
             f"{state} from the target; c, sigma, b: the family's primary term, the tightest at the "
             "metric window"
             + ("; its further terms are in the JSON" if any(b.envelope is not None and b.envelope.terms
                                                            for b in cert.bounds) else "")
             + "); ultimate = bound on limsup |x_p|")
    if attained:
        title += ("; [attained, certified]: the worst case falsify found, and the bound (dwell time: "
                  "[certified, attained]); envelope reached: largest |x_p(t)| / envelope(t) found; (above the "
                  "limsup bound in a finite window): a settled window's max above the ultimate bound but within the "
                  "envelope over the window, a warning, not a counterexample (a limsup cannot be refuted by a finite "
                  "run; a longer falsify --horizon tells a late transient from a violation); not settled: "
                  "falsify's window lies inside the envelope's transient, so it cannot test the limsup and its "
                  "window max is checked against the envelope over the window instead")
    bt = Table(title=escape(title))
    cols = ["Delta", "ultimate |x_p|", "c", "sigma", "b"] + (["envelope reached"] if attained else []) + \
        ["min ISI steady state [s]", "max rate per neuron [1/s]", "min ISI from t=0 [s]", "|y_hat_e| tight",
         "|y_hat_e| seed"] + [f"|{r.error}| {kind}" for r in others for kind in ("tight", "seed")]
    for col in cols:
        bt.add_column(col, justify="right")
    for b in cert.bounds:
        env = b.envelope
        isi = min(min(r) for r in b.min_interspike_time) if b.min_interspike_time else None
        tight = b.tight.spike_norm("y_hat_e")
        isi0 = min(min(r) for r in b.dwell_time_from_t0) if b.dwell_time_from_t0 else None
        env_c, env_sigma, env_b = ("-",) * 3 if env is None else (_num(env.c), _num(env.sigma), _num(env.b))
        a = b.attained
        ult, isi0_text = _num(b.ultimate_bound_xp), _num(isi0)
        reached = []
        if attained:
            if a is not None and a.ultimate_bound is not None and b.ultimate_bound_xp is not None:
                if not a.ultimate_settled:
                    ult = escape(f"{ult} (not settled: window inside the transient; {_num(a.ultimate_bound)} <= "
                                 f"{_num(a.ultimate_window_envelope)} there)")
                else:
                    ult = escape(bracket(_num(a.ultimate_bound), ult, a.ultimate_bound > b.ultimate_bound_xp))
                    if a.ultimate_beaten:
                        ult += escape(f" (beyond the envelope over the window {_num(a.ultimate_window_envelope)}: "
                                      "beaten)")
                    elif a.ultimate_above_limsup(b.ultimate_bound_xp):  # a warning (THEORY 8)
                        ult += " (above the limsup bound in a finite window)"
            if a is not None and a.dwell_time is not None and a.dwell_certified is not None:
                crossed = a.dwell_certified > a.dwell_time
                isi0_text = escape(bracket(_num(a.dwell_certified), _num(a.dwell_time), crossed))
            reached = [_num(None if a is None else a.envelope_ratio)]
        bt.add_row(escape("continuous" if b.threshold is None else b.threshold.text()), ult,
                   env_c, env_sigma, env_b, *reached, _num(isi),
                   _num(1 / isi if isi else None), isi0_text, _bound_num(tight),
                   _bound_num(b.seed.get("y_hat_e_bound")),
                   *(_bound_num(v) for r in others
                     for v in (b.tight.spike_norm(r.error), b.seed.get(f"{r.name}_y_hat_e_bound"))))
    console.print(bt)
    colour = {"certified": "bold green", "stable_no_bounds": "bold yellow", "not_certified": "bold red"}[cert.verdict]
    failed = ", ".join(c.id for c in cert.failed())
    console.print(f"[{colour}]{cert.verdict_text}[/]" + (f"  failed: {failed}" if failed else "")
                  + f"   ({cert.wall_time_s:.2f} s, sha256 {(cert.spec_sha256 or '')[:12]})")
    if cert.no_bound_reason is not None:
        console.print(f"why: {cert.no_bound_reason} (what to try: the bounds check above)", markup=False)
    quality = next((c for c in cert.checks if c.id == "bound_quality"), None)
    if quality is not None and quality.data.get("vacuous"):
        console.print("[bold yellow]VACUOUS BOUNDS[/]  sound, but far beyond anything usable (bound_quality): "
                      + escape("; ".join(quality.data.get("findings") or [])))
