"""Marker blocks: the part of a ``benchmarks/*.md`` file that one benchmark script writes.

A block is the lines between ::

    <!-- bench_simulate:begin -->
    ...
    <!-- bench_simulate:end -->

named after the script that writes it (one block per script, listed in :data:`BLOCKS`).
``script.py --write`` calls :func:`write_block`, which replaces that block and leaves the
rest of the file as it was: every figure in the docs is written by the script that
measures it, and prose around a block (what it measures, how to read it) is kept.
tests/test_benchmarks.py holds the files to this table.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: Every marker block: its name (the script's), the file it is in and the script that writes it.
BLOCKS: dict[str, tuple[str, str]] = {
    "bench_simulate": ("benchmarks/RESULTS.md", "benchmarks/bench_simulate.py"),
    "bench_scaling": ("benchmarks/RESULTS.md", "benchmarks/bench_scaling.py"),
    "bench_cli": ("benchmarks/RESULTS.md", "benchmarks/bench_cli.py"),
    "bench_certify": ("benchmarks/RESULTS.md", "benchmarks/bench_certify.py"),
    "bench_first_run": ("benchmarks/RESULTS.md", "benchmarks/bench_first_run.py"),
    "fuzz_spec": ("benchmarks/RESULTS.md", "benchmarks/fuzz_spec.py"),
    "bench_falsify": ("benchmarks/FALSIFY.md", "benchmarks/bench_falsify.py"),
    "falsify_soundness": ("benchmarks/FALSIFY_SOUNDNESS.md", "benchmarks/falsify_soundness.py"),
    "bench_design": ("benchmarks/DESIGN.md", "benchmarks/bench_design.py"),
    "compare_certificates": ("benchmarks/RESULTS.md", "tools/compare_certificates.py"),
    "bench_network": ("benchmarks/NETWORK.md", "benchmarks/bench_network.py"),
}


def markers(name: str) -> tuple[str, str]:
    """The begin and end lines of block ``name``."""
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def replace_block(text: str, name: str, body: str, where: str = "the text") -> str:
    """``text`` with the lines between the markers of block ``name`` replaced by ``body``.

    Raises
    ------
    ValueError
        When the block is not there exactly once (begin before end, each marker a line of
        its own), or ``body`` holds a marker line itself.
    """
    begin, end = markers(name)
    lines = text.split("\n")
    starts = [i for i, line in enumerate(lines) if line.strip() == begin]
    ends = [i for i, line in enumerate(lines) if line.strip() == end]
    if len(starts) != 1 or len(ends) != 1 or starts[0] > ends[0]:
        order = ", in the wrong order" if starts and ends and starts[0] > ends[0] else ""
        raise ValueError(f"{where}: expected one block {begin} ... {end} (found {len(starts)} begin and "
                         f"{len(ends)} end lines{order}); add the two marker lines where the figures go")
    new = body.strip("\n").split("\n")
    if any(line.strip().startswith("<!-- ") and line.strip().endswith((":begin -->", ":end -->")) for line in new):
        raise ValueError(f"{where}: the new text of block {name} holds a marker line")
    return "\n".join(lines[:starts[0] + 1] + new + lines[ends[0]:])


def read_block(text: str, name: str) -> str:
    """The lines between the markers of block ``name`` (ValueError when it is not there once)."""
    begin, end = markers(name)
    lines = [line.strip() for line in text.split("\n")]
    if lines.count(begin) != 1 or lines.count(end) != 1 or lines.index(begin) > lines.index(end):
        raise ValueError(f"expected one block {begin} ... {end}")
    raw = text.split("\n")
    return "\n".join(raw[lines.index(begin) + 1:lines.index(end)])


def write_block(name: str, body: str, root: Path = ROOT) -> Path:
    """Replace block ``name`` of its file (:data:`BLOCKS`) by ``body``, atomically; returns
    the file."""
    relative, _script = BLOCKS[name]
    path = root / relative
    text = replace_block(path.read_text(encoding="utf-8"), name, body, where=relative)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    print(f"wrote block {name} of {relative}")
    return path


class Report:
    """The lines of a benchmark's report: printed as they come, kept for ``--write``."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def __call__(self, text: str = "") -> None:
        print(text, flush=True)
        self.lines += str(text).split("\n")

    def text(self) -> str:
        return "\n".join(self.lines).strip("\n")
