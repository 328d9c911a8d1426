"""Shared CLI plumbing: atomic output files, progress on stderr, JSON."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ..errors import SpecError

__all__ = ["write_atomic", "write_json", "progress_reporter", "show_progress"]


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and rename: never half-written."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise SpecError("directory does not exist", path=str(path), expected="an existing output directory")
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
