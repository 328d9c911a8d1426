"""The ``spikecert`` command line: one module per command, each thin.

Building the parser imports every command module, so they import the numerical stack
(scipy, cvxpy, numba, the spec loader, certify, simulate) inside ``run``, never at module
level: ``--help`` and ``--version`` answer at once, importing no third-party package, not
even numpy (tests/cli/test_main_cli.py checks it; benchmarks/bench_cli.py times it).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

from .. import __version__
from .._warnings import quiet_float_warnings
from ..errors import SimulationError, SpikecertError

__all__ = ["main", "EXIT_OK", "EXIT_FAIL", "EXIT_INPUT", "EXIT_STOPPED", "EXIT_INTERNAL", "EXIT_CODES",
           "exit_codes_help"]

# Exit codes (README's table; docs/ci.md).  One meaning each.
EXIT_OK = 0  # certified with bounds / simulation validated against an envelope
EXIT_FAIL = 1  # not certified, no quantitative bound, or a certified bound beaten in simulation
EXIT_INPUT = 2  # bad input or usage: one line naming the file and the place in it
EXIT_STOPPED = 3  # the simulation stopped (Zeno guard, non-finite state): the loop could not be run
EXIT_INTERNAL = 4  # an internal error (a bug in spikecert): one line, and a request for a bug report

# One module per command, each with add_parser(subparsers) setting ``run``.
COMMANDS = ("certify", "verify", "simulate", "falsify", "design", "report", "check", "sweep", "examples")

_INPUT = "bad input or usage (one line naming the file and the place in it; nothing half-written)"
_INTERNAL = "internal error, a bug in spikecert (one line asking for a bug report)"

# The exit codes each command can return, with their meaning for it: the one list that
# the --help of every command prints (exit_codes_help).  main() maps a SimulationError to
# 3, any other SpikecertError to 2 and any other exception to 4; certify, report (which
# reports a stopped simulation in the page) and check (a failed validation) never see a
# SimulationError, so only simulate, falsify and design return 3.
EXIT_CODES: dict[str | None, dict[int, str]] = {
    None: {  # the program itself (spikecert --help)
        EXIT_OK: "certified with quantitative bounds (simulate: and no trajectory left its certified envelope)",
        EXIT_FAIL: "not certified, certified stable without a quantitative bound, or a certified bound beaten "
                   "in simulation",
        EXIT_INPUT: _INPUT,
        EXIT_STOPPED: "the simulation stopped (Zeno guard, non-finite state; simulate only)",
        EXIT_INTERNAL: _INTERNAL,
    },
    "certify": {
        EXIT_OK: "certified with quantitative bounds",
        EXIT_FAIL: "not certified, or certified stable without a quantitative bound",
        EXIT_INPUT: _INPUT,
        EXIT_INTERNAL: _INTERNAL,
    },
    "verify": {
        EXIT_OK: "every claim of the certificate was verified from its witnesses",
        EXIT_FAIL: "some claim failed to verify, or has no checker yet (each is named)",
        EXIT_INPUT: "bad input or usage (one line naming the file and the place in it), also a certificate of "
                    "another spec, of version 2 (no witnesses), without the loop's checks or with a missing witness",
        EXIT_INTERNAL: _INTERNAL,
    },
    "simulate": {
        EXIT_OK: "certified, and every trajectory stayed in its certified envelope and kept the certified "
                 "dwell time",
        EXIT_FAIL: "not certified, no envelope to validate a case against, or an envelope or dwell time beaten",
        EXIT_INPUT: _INPUT,
        EXIT_STOPPED: "the simulation stopped (Zeno guard, non-finite state): the loop could not be simulated",
        EXIT_INTERNAL: _INTERNAL,
    },
    "falsify": {
        EXIT_OK: "certified, and no witness beat a certified bound",
        EXIT_FAIL: "not certified (nothing to falsify), or a witness beat a certified bound (a soundness bug)",
        EXIT_INPUT: _INPUT,
        EXIT_STOPPED: "a simulation stopped (non-finite state): the loop could not be simulated",
        EXIT_INTERNAL: _INTERNAL,
    },
    "design": {
        EXIT_OK: "a design meeting the target was found, written and certified by certify (with --simulate: "
                 "and no trajectory left its certified envelope)",
        EXIT_FAIL: "the written design's certificate fails, or a simulated trajectory left its envelope "
                   "(a soundness bug)",
        EXIT_INPUT: _INPUT + "; also a target no allowed design reaches (the message gives the floor)",
        EXIT_STOPPED: "a simulation stopped (non-finite state)",
        EXIT_INTERNAL: _INTERNAL,
    },
    "report": {
        EXIT_OK: "certified with quantitative bounds and, when simulated, sound",
        EXIT_FAIL: "otherwise (not certified, no quantitative bound, unsound or not validated; a stopped "
                   "simulation is reported in the page)",
        EXIT_INPUT: _INPUT,
        EXIT_INTERNAL: _INTERNAL,
    },
    "check": {
        EXIT_OK: "all certified (no regression with --baseline, validated with --validate)",
        EXIT_FAIL: "some spec not certified, with vacuous bounds, regressed or not validated",
        EXIT_INPUT: "some spec could not be checked (bad input), or a bad option",
        EXIT_INTERNAL: "spikecert failed on some spec (an internal error: a bug to report)",
    },
    "sweep": {
        EXIT_OK: "every point ran (certified or not: the table says which)",
        EXIT_FAIL: "some point failed (its row has the error)",
        EXIT_INPUT: _INPUT + "; also an axis that is not a parameter of the spec (the message lists them), a "
                             "missing optional package (the pip line), and a Dask scheduler that does not answer or "
                             "a cluster without a worker for --dask-timeout seconds (nothing is written)",
        EXIT_INTERNAL: _INTERNAL,
    },
    "examples": {
        EXIT_OK: "the examples were written",
        EXIT_INPUT: "bad input or usage: DIR is not a directory or cannot be written, or already has example "
                    "files (without --force); one line, and nothing written",
        EXIT_INTERNAL: _INTERNAL,
    },
}
# What the list alone does not say (several codes could apply).
_EXIT_NOTES: dict[str | None, str] = {
    None: "Each command's --help lists the codes it returns.",
    "check": "4 wins over 2, 2 over 1; every spec is still checked and reported.",
    "report": "With --from-sweep: 0 once the page is written (the verdicts are in it), 2 for a bad table.",
}


def exit_codes_help(command: str | None) -> str:
    """The exit-code paragraph of ``command``'s --help (``None``: the program's), from
    :data:`EXIT_CODES`."""
    codes = EXIT_CODES[command]
    text = "Exit codes: " + "; ".join(f"{code}: {meaning}" for code, meaning in sorted(codes.items())) + "."
    return f"{text} {_EXIT_NOTES[command]}" if command in _EXIT_NOTES else text


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spikecert",
        description="Certify, simulate and report feedback loops with spiking sensor links.",
        epilog=exit_codes_help(None),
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
        sub.choices[name].epilog = exit_codes_help(name)
    return parser


@contextlib.contextmanager
def _sigterm_exits() -> Iterator[None]:
    """SIGTERM (a CI job's timeout, ``docker stop``) raises SystemExit(143) in the main
    thread, so that the command's cleanup runs: half-written outputs removed, worker
    processes terminated (spikecert/_workers.py).  The previous handler is restored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminated(signum: int, _frame: object) -> None:
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (see ``EXIT_*``: 0 ok, 1 not certified / unsound,
    2 bad input, 3 simulation stopped, 4 internal error; 130 on SIGINT, 143 on SIGTERM).

    Without ``argv`` (the ``spikecert`` program, ``python -m spikecert``: the process
    ends when this returns), every object is frozen out of the garbage collector on the
    way out (:func:`gc.freeze`): the interpreter's teardown otherwise walks the millions
    of objects of numba, llvmlite, scipy and cvxpy, which took 3.8-4.7 s after a short
    ``simulate`` on a loaded 2-core machine (0.3 s frozen), longer than the 2 s a
    SIGTERM has to end the program in.  Files are closed by their owners before that
    (the outputs are written and closed, or removed, by :mod:`spikecert.export`).
    """
    try:
        return _main(argv)
    finally:
        if argv is None:
            gc.freeze()


def _main(argv: Sequence[str] | None) -> int:
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: usage errors exit 2, --help/--version exit 0
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        with quiet_float_warnings(), _sigterm_exits():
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
