"""Shared CLI plumbing: atomic output files, ``-`` for stdout and stdin, progress on stderr, JSON."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from .. import __version__
from ..errors import SpecError
from ..export import check_output as check_output
from ..export import check_output_directory as check_output_directory
from ..export import make_directories as make_directories
from ..export import write_atomic as write_atomic
from ..export import write_output as write_output

__all__ = ["STDIO", "SPEC_HELP", "DEFAULT_MAX_WORK", "add_max_work_option", "max_work", "check_deltas", "check_output",
           "check_output_directory", "check_run_options",
           "check_stdio", "human_stream", "make_directories", "read_input", "refuse_options",
           "check_certificate_options", "write_atomic", "write_json", "write_output", "write_text",
           "progress_reporter", "show_progress", "read_falsification", "load_json", "input_name", "read_document",
           "certificate_for", "store_certificate", "add_certificate_options", "warm_kernels", "banner"]

T = TypeVar("T")

# ``-`` as an output option: standard output; as the spec or an input file: standard input.
STDIO = "-"
# The help of every command's spec argument.
SPEC_HELP = "spec file, TOML or JSON ('-' = stdin, read as JSON when it begins with '{', else as TOML)"


# The default of spikecert.simulate.cases.DEFAULT_MAX_WORK, repeated here so that building
# the parser imports no numerical package (tests/cli/test_simulate_cli.py checks they agree).
DEFAULT_MAX_WORK = 1e9


def add_max_work_option(p, what: str = "a run") -> None:
    """``--max-work N`` of the commands that simulate (``None`` when not given:
    :func:`max_work` gives the default)."""
    p.add_argument("--max-work", type=float, default=None, metavar="N",
                   help=f"refuse, before it starts, {what} estimated above N integrator steps (default "
                        f"{DEFAULT_MAX_WORK:.0e}".replace("e+0", "e") + "; 'inf': no limit). The estimate, printed "
                        "when it refuses: the "
                        "horizon over the loop's largest step, plus a step per spike at the certified rates, "
                        "summed over the trajectories")


def max_work(args) -> float:
    """The ``--max-work`` limit of ``args`` (its default when not given), checked: a
    positive number."""
    value = getattr(args, "max_work", None)
    if value is None:
        return DEFAULT_MAX_WORK
    if not value > 0:
        raise SpecError("must be a positive number", path="--max-work", found=value,
                        expected="a number of integrator steps such as 1e10, or inf for no limit")
    return float(value)


def check_deltas(deltas: list[float] | None) -> None:
    """``--delta`` values must be finite and positive."""
    if deltas is not None and any(not math.isfinite(d) or d <= 0 for d in deltas):
        raise SpecError("must be finite and positive", path="--delta", found=deltas,
                        expected="thresholds 0 < D < inf")


def check_run_options(args) -> None:
    """The simulation options shared by ``simulate`` and ``report``: --delta,
    --workers, --horizon, --max-ics, --max-work."""
    check_deltas(args.delta)
    max_work(args)
    if args.workers is not None and args.workers < 1:
        raise SpecError("must be >= 1", path="--workers", found=args.workers)
    if args.horizon is not None and not args.horizon > 0:
        raise SpecError("must be positive", path="--horizon", found=args.horizon)
    if args.max_ics is not None and args.max_ics < 1:
        raise SpecError("must be >= 1", path="--max-ics", found=args.max_ics)


def refuse_options(options: Sequence[tuple[str, object]], message: str, expected: str) -> None:
    """Refuse the first of ``options`` (``(flag, value)`` pairs) that was given (a value
    other than None and False): an option the command would silently ignore in this
    combination is a usage error (exit 2), not a surprise (issue 24.5)."""
    for flag, value in options:
        if value is not None and value is not False:
            raise SpecError(message, path=flag, expected=expected)


def check_stdio(*options: tuple[str, object], stream: str = "stdout") -> None:
    """At most one of ``options`` (``(name, value)`` pairs) is ``'-'``: standard output
    (``stream='stdin'``: standard input) carries one document only.

    A value may be a list (``check``'s specs, ``report --from-json``); each ``'-'`` in it counts.
    """
    named = []
    for option, value in options:
        values = value if isinstance(value, (list, tuple)) else [value]
        named += [option] * sum(str(v) == STDIO for v in values if v is not None)
    if len(named) > 1:
        distinct = list(dict.fromkeys(named))
        if len(distinct) == 1:
            both = f"{named[0]} more than once"
        elif len(distinct) == 2:
            both = f"both {distinct[0]} and {distinct[1]}"
        else:
            both = ", ".join(distinct[:-1]) + f" and {distinct[-1]}"
        what, others = ("output", "write the others to files") if stream == "stdout" else \
            ("input", "read the others from files")
        raise SpecError(f"is given to {both}", path=STDIO,
                        expected=f"standard {what} ('-') for one of them only ({others})")


def human_stream(*targets: object):
    """Where a command prints its tables and summary lines: stdout, or stderr when one of
    its outputs ``targets`` is ``'-'`` (stdout then carries only that document)."""
    return sys.stderr if any(str(t) == STDIO for t in targets if t is not None) else sys.stdout


def write_text(target: str | Path | None, text: str) -> None:
    """Write ``text`` to ``target``: ``'-'`` = stdout, ``None`` = nowhere, else a file
    written atomically (:func:`write_atomic`)."""
    if target is None:
        return
    write_output(target, text)


def read_input(path: str) -> str:
    """The text of the input file ``path`` (``'-'``: standard input, named ``<stdin>``)."""
    from ..spec.loader import STDIN_NAME

    name = STDIN_NAME if path == STDIO else path
    try:
        if path == STDIO:
            if sys.stdin is None or sys.stdin.isatty():
                raise SpecError("is a terminal or closed", file=name, expected="a document piped or redirected in")
            raw = sys.stdin.buffer.read()
        else:
            with open(path, "rb") as fh:
                raw = fh.read()
    except OSError as exc:
        raise SpecError(f"cannot be read: {exc.strerror}", file=name) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError("is not UTF-8 text", file=name) from None


def write_json(target: str | None, payload: dict) -> None:
    """Write ``payload`` to ``target`` ('-' = stdout, None = nowhere)."""
    if target is not None:
        write_text(target, json.dumps(payload, indent=2, allow_nan=False) + "\n")


def show_progress(quiet: bool) -> bool:
    """Progress is shown on stderr only when it is a terminal and not --quiet."""
    return not quiet and sys.stderr.isatty()


def warm_kernels(quiet: bool, command: str) -> None:
    """Compile the simulation kernels now when their on-disk cache is cold (issue 13).

    Cold (no warm marker, :mod:`spikecert._jit`): "compiling simulation kernels, once,
    about N s" on stderr when progress is shown (:func:`show_progress`), N the compile time
    recorded here last (or :data:`spikecert._jit.DEFAULT_COMPILE_SECONDS`), then
    :func:`spikecert.simulate.warmup`.  Warm: nothing (the first simulation loads the
    kernels from the cache, in a fraction of a second).  A warmup that fails is left to the
    simulation, which compiles on first use and reports the error there.

    Not overlapped with certify: on 2 cores, a warmup thread made the pair slower (numba's
    compiler and certify contend for the GIL; benchmarks/RESULTS.md, "First run").
    """
    from .._jit import cache_dir, compile_estimate, is_warm

    if is_warm():
        return
    if show_progress(quiet):
        seconds, measured = compile_estimate()
        print(f"spikecert {command}: compiling simulation kernels, once, about {seconds:.0f} s"
              f"{'' if measured else ' (not measured here yet)'}; cached in {cache_dir()}", file=sys.stderr)
    from ..simulate import warmup

    try:
        warmup()
    except Exception:  # noqa: BLE001 - the simulation compiles again and reports it
        pass


@contextmanager
def progress_reporter(quiet: bool, description: str, total: int | None = None):
    """Yield ``(advance, describe)`` callables driving a rich progress bar on stderr."""
    if not show_progress(quiet):
        yield (lambda n=1: None), (lambda text: None)
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    columns = [SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn()] if total else [SpinnerColumn(), TextColumn("{task.description}"),
                                                   TimeElapsedColumn()]
    with Progress(*columns, console=Console(stderr=True), transient=True) as prog:
        task = prog.add_task(description, total=total)
        yield (lambda n=1: prog.advance(task, n)), (lambda text: prog.update(task, description=text))


def read_falsification(path: str, study):
    """The falsification document at ``path``, checked to be of ``study``'s spec."""
    from ..falsify import Falsification
    from ..spec.loader import STDIN_NAME

    text = read_input(path)  # '-': standard input
    name = STDIN_NAME if path == STDIO else path
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SpecError(f"is not JSON ({exc})", path=name) from None
    doc = Falsification.from_dict(data, name)
    if doc.spec_sha256 and study.sha256 and doc.spec_sha256 != study.sha256:
        raise SpecError(f"was written for another spec (sha256 {doc.spec_sha256[:12]}, this one {study.sha256[:12]})",
                        path=name, expected=f"a falsification of {study.source}")
    return doc


def load_json(path: str, what: str) -> dict:
    text = read_input(path)  # '-': standard input
    name = input_name(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SpecError(f"is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}", file=name) from None
    if not isinstance(data, dict):
        raise SpecError("top level is not an object", file=name, expected=f"the {what} JSON object")
    return data


def banner(command: str, *specs: str) -> str:
    """The first line of a command's terminal output, ``spikecert 0.3.0 certify
    examples/arm.toml``: the version, the command and its spec(s) (``<stdin>`` for ``-``),
    so that an output pasted into an issue or kept in a CI log says what made it."""
    return " ".join(["spikecert", __version__, command, *(input_name(s) for s in specs)])


def input_name(path: str) -> str:
    """An input file as errors name it (``<stdin>`` for ``'-'``)."""
    from ..spec.loader import spec_source

    return spec_source(path)


def read_document(path: str, what: str, read: Callable[[dict], T], command: str) -> T:
    """The typed document of a JSON file (``Certificate.from_dict``,
    ``SimulationDocument.from_dict``): another format or version, or a missing or
    malformed field, is a SpecError naming the file."""
    data = load_json(path, what)
    try:
        return read(data)
    except KeyError as exc:
        problem = f"has no {exc.args[0]!r}"
    except (ValueError, TypeError) as exc:
        problem = str(exc)
    raise SpecError(problem, file=input_name(path),
                    expected=f"the {what} JSON written by `{command}` (rerun it with this spikecert, {__version__})")


def certificate_for(study, args, *, command: str, tol=None):
    """The certificate ``simulate`` / ``report`` validate against: ``--certificate
    CERT.json`` when given (of this spec, this spikecert, made for initial conditions that
    cover the ones simulated), else the cache (:mod:`spikecert.certify.cache`; not with
    ``--no-cache``), else certified here and stored in the cache."""
    from ..certify import cache as C
    from ..certify import certify
    from ..certify.result import Certificate

    given = getattr(args, "certificate", None)
    if given is not None:
        cert = read_document(given, "certificate", Certificate.from_dict, "spikecert certify --json")
        if cert.versions.get("spikecert") != __version__:
            raise SpecError(f"was made by spikecert {cert.versions.get('spikecert')}", file=input_name(given),
                            expected=f"a certificate of this spikecert ({__version__}): certify again")
        from ..simulate.study import check_certificate_covers

        try:
            check_certificate_covers(cert, study)
        except SpecError as exc:
            raise exc.with_context(file=input_name(given)) from None
        return cert
    use_cache = not getattr(args, "no_cache", False)
    cached = C.load_cached(study) if use_cache else None
    if cached is not None:
        if not args.quiet:
            print(f"{command}: the certificate of this spec was reused from the cache ({C.cache_path(study)}; "
                  "--no-cache to certify again)", file=sys.stderr)
        return cached
    with progress_reporter(args.quiet, "certifying") as (_adv, describe):
        cert = certify(study, progress=describe)
    if use_cache:
        store_certificate(study, cert, command=command, quiet=args.quiet)
    return cert


def store_certificate(study, cert, *, command: str, quiet: bool) -> None:
    """Keep ``cert`` in the cache; a cache that cannot be written is said, not an error."""
    from ..certify import cache as C

    try:
        C.store(study, cert)
    except (OSError, SpecError) as exc:
        if not quiet:
            print(f"{command}: the certificate was not cached ({exc})", file=sys.stderr)


def check_certificate_options(args) -> None:
    """``--no-cache`` does nothing beside ``--certificate`` (nothing is certified or
    stored): refused."""
    if getattr(args, "certificate", None) is not None:
        refuse_options([("--no-cache", getattr(args, "no_cache", False))], "cannot be combined with --certificate",
                       "one of the two (--certificate: validate against that file; --no-cache: certify again)")


def add_certificate_options(p) -> None:
    """``--certificate CERT.json`` and ``--no-cache`` of ``simulate`` and ``report``."""
    p.add_argument("--certificate", metavar="CERT.json",
                   help="validate against this certificate (`spikecert certify --json`) instead of certifying "
                        "again; it must be of this spec and made for its initial conditions ('-' = stdin)")
    p.add_argument("--no-cache", action="store_true",
                   help="certify again even when the certificate cache has this spec's certificate, "
                        "and do not store it (not with --certificate)")


def bracket(lower: str, upper: str, crossed: bool) -> str:
    """A falsify interval as text: ``[lower, upper]``, or ``lower > upper`` when the
    witness went beyond what it is compared with (then it brackets nothing)."""
    return f"{lower} > {upper}" if crossed else f"[{lower}, {upper}]"
