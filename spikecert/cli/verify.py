"""``spikecert verify SPEC CERT.json``: re-check a stored certificate from its witnesses.

Thin: parse, call :func:`spikecert.verify.verify`, print one line per claim, write the
JSON.  Exit 0 only when every claim was verified; a claim that failed or has no checker
yet is 1 (issue 29).
"""

from __future__ import annotations

import argparse

from . import EXIT_FAIL, EXIT_OK
from ._common import SPEC_HELP, banner, check_output, check_stdio, human_stream, input_name, load_json, write_json

__all__ = ["add_parser", "run"]

_WORD = {"verified": "verified", "failed": "FAILED", "unchecked": "unchecked"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("verify", help="re-check a stored certificate from its witnesses, calling no solver",
                       description="Rebuild the loop from SPEC (its sha256 must be the certificate's) and re-check "
                                   "every claim of CERT.json (each check, each bound of each case) from the "
                                   "certificate's witnesses alone, with rigorous floating-point arithmetic "
                                   "(Rump's positive-definiteness test; docs/THEORY.md, 'The checker'). A claim "
                                   "without a checker yet is reported as not verified.")
    p.add_argument("spec", help=SPEC_HELP)
    p.add_argument("certificate", metavar="CERT.json",
                   help="the certificate JSON written by `spikecert certify --json` (version 3; '-' = stdin)")
    p.add_argument("--json", metavar="PATH", help="write the verification JSON to PATH ('-' = stdout)")
    p.add_argument("--quiet", action="store_true", help="print nothing (exit code only)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..verify import verify

    check_output(args.json, "--json")
    check_stdio(("SPEC", args.spec), ("CERT.json", args.certificate), stream="stdin")
    data = load_json(args.certificate, "certificate")
    result = verify(args.spec, data, name=input_name(args.certificate))
    write_json(args.json, result.to_dict())
    if not args.quiet:
        out = human_stream(args.json)
        print(banner("verify", args.spec, args.certificate), file=out)
        width = max(len(c.claim) for c in result.claims) if result.claims else 0
        for c in result.claims:
            print(f"{_WORD[c.status]:<12} {c.claim:<{width}}  {c.detail}", file=out)
        n = result.counts()
        verdict = "VERIFIED" if result.passed else "NOT VERIFIED"
        print(f"{verdict}   ({n['verified']} verified, {n['failed']} failed, {n['unchecked']} unchecked: no checker "
              f"yet or nothing claimed; of {len(result.claims)} claims; {result.wall_time_s:.2f} s)", file=out)
    return EXIT_OK if result.passed else EXIT_FAIL
