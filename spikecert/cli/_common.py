"""Shared CLI plumbing: atomic output files, progress on stderr, JSON."""

from __future__ import annotations

import json
import math
import sys
from contextlib import contextmanager

from ..errors import SpecError
from ..export import check_output as check_output
from ..export import write_atomic as write_atomic
from ..export import write_output as write_output

__all__ = ["check_deltas", "check_output", "check_run_options", "write_atomic", "write_json", "progress_reporter",
           "show_progress", "read_falsification", "write_output", "check_stdout"]


def check_deltas(deltas: list[float] | None) -> None:
    """``--delta`` values must be finite and positive."""
    if deltas is not None and any(not math.isfinite(d) or d <= 0 for d in deltas):
        raise SpecError("must be finite and positive", path="--delta", found=deltas,
                        expected="thresholds 0 < D < inf")


def check_run_options(args) -> None:
    """The simulation options shared by ``simulate`` and ``report``: --delta,
    --workers, --horizon, --max-ics."""
    check_deltas(args.delta)
    if args.workers is not None and args.workers < 1:
        raise SpecError("must be >= 1", path="--workers", found=args.workers)
    if args.horizon is not None and not args.horizon > 0:
        raise SpecError("must be positive", path="--horizon", found=args.horizon)
    if args.max_ics is not None and args.max_ics < 1:
        raise SpecError("must be >= 1", path="--max-ics", found=args.max_ics)


def check_stdout(*targets: tuple[str | None, str]) -> None:
    """At most one of the outputs ``(target, option)`` may go to stdout ('-')."""
    to_stdout = [option for target, option in targets if target == "-"]
    if len(to_stdout) > 1:
        raise SpecError("both write to stdout ('-')", path=" and ".join(to_stdout),
                        expected="at most one output to stdout; give the others a file path")


def write_json(target: str | None, payload: dict) -> None:
    """Write ``payload`` to ``target`` ('-' = stdout, None = nowhere)."""
    if target is None:
        return
    text = json.dumps(payload, indent=2, allow_nan=False) + "\n"
    if target == "-":
        sys.stdout.write(text)
    else:
        write_atomic(target, text)


def show_progress(quiet: bool) -> bool:
    """Progress is shown on stderr only when it is a terminal and not --quiet."""
    return not quiet and sys.stderr.isatty()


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

    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as exc:
        raise SpecError(f"cannot be read: {exc.strerror}", path=path) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"is not JSON ({exc})", path=path) from None
    doc = Falsification.from_dict(data, path)
    if doc.spec_sha256 and study.sha256 and doc.spec_sha256 != study.sha256:
        raise SpecError(f"was written for another spec (sha256 {doc.spec_sha256[:12]}, this one {study.sha256[:12]})",
                        path=path, expected=f"a falsification of {study.source}")
    return doc
