"""The ``spikecert`` command line: one module per command, each thin.

Building the parser imports every command module, so they import the numerical stack
(scipy, cvxpy, numba, the spec loader, certify, simulate) inside ``run``, never at module
level: ``--help`` and ``--version`` answer at once (tests/cli/test_main_cli.py checks it;
numpy alone is imported, by ``check``'s defaults in spikecert/ci/validation.py).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Sequence

from .. import __version__
from ..errors import SimulationError, SpikecertError

__all__ = ["main", "EXIT_OK", "EXIT_FAIL", "EXIT_INPUT", "EXIT_STOPPED", "EXIT_INTERNAL"]

# Exit codes (README "Exit codes"; docs/ci.md).  One meaning each.
EXIT_OK = 0  # certified with bounds / simulation validated against an envelope
EXIT_FAIL = 1  # not certified, no quantitative bound, or a certified bound beaten in simulation
EXIT_INPUT = 2  # bad input or usage: one line naming the file and the place in it
EXIT_STOPPED = 3  # the simulation stopped (Zeno guard, non-finite state): the loop could not be run
EXIT_INTERNAL = 4  # an internal error (a bug in spikecert): one line, and a request for a bug report

# One module per command, each with add_parser(subparsers) setting ``run``.
COMMANDS = ("certify", "simulate", "report", "check")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spikecert",
        description="Certify, simulate and report feedback loops with spiking sensor links.",
    )
    parser.add_argument("--version", action="version", version=f"spikecert {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:  # command not built yet
            if exc.name != f"{__name__}.{name}":
                raise
            continue
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (see ``EXIT_*``: 0 ok, 1 not certified / unsound,
    2 bad input, 3 simulation stopped, 4 internal error)."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: usage errors exit 2, --help/--version exit 0
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        with warnings.catch_warnings():
            # Floating-point warnings of numpy/scipy are not messages for the user: every
            # result they could concern is checked (finite, verified) where it is used.
            warnings.simplefilter("ignore", RuntimeWarning)
            warnings.filterwarnings("ignore", module=r"scipy\..*")
            return int(args.run(args))
    except SimulationError as exc:  # the run failed (e.g. a diverging loop), not the input
        print(f"spikecert {args.command}: simulation stopped: {exc}", file=sys.stderr)
        return EXIT_STOPPED
    except SpikecertError as exc:
        print(f"spikecert {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("spikecert: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `spikecert check ... | head`
        sys.stderr.close()
        return EXIT_FAIL
    except Exception as exc:  # last resort: a bug; never a traceback for the user
        where = getattr(args, "spec", None) or getattr(args, "specs", None)
        print(f"spikecert {args.command}: internal error ({type(exc).__name__}: {exc})"
              + (f" while processing {where}" if where else "")
              + "; this is a bug in spikecert: please report it with the spec and the command"
              + " (set SPIKECERT_TRACEBACK=1 to see the traceback)", file=sys.stderr)
        if os.environ.get("SPIKECERT_TRACEBACK"):
            raise
        return EXIT_INTERNAL
