"""The ``spikecert`` command line: one module per command, each thin."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import SimulationError, SpikecertError

__all__ = ["main"]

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
    """Run the CLI; returns the exit code (0 ok, 1 not certified / unsound, 2 bad input)."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: usage errors exit 2, --help/--version exit 0
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.run(args))
    except SimulationError as exc:  # the run failed (e.g. a diverging loop), not the input
        print(f"spikecert {args.command}: simulation stopped: {exc}", file=sys.stderr)
        return 1
    except SpikecertError as exc:
        print(f"spikecert {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("spikecert: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `spikecert check ... | head`
        sys.stderr.close()
        return 1
