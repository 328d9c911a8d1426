"""The figures in benchmarks/*.md are written by the scripts that measure them (issue 24):
every benchmark script has ``--write``, which replaces its own marker block
(benchmarks/_markers.py) and nothing else.  Fast: no benchmark is run; the scripts are
read as text."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCHMARKS = ROOT / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import _markers  # noqa: E402  (benchmarks/ is not a package)

MARKER = re.compile(r"^<!-- ([\w.-]+):(begin|end) -->$")
SCRIPTS = sorted(p for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_"))
DOCUMENTS = sorted([*BENCHMARKS.glob("*.md"), *(ROOT / "docs").rglob("*.md"), ROOT / "README.md"])


def marker_lines(path: Path) -> list[tuple[str, str]]:
    return [m.groups() for line in path.read_text(encoding="utf-8").splitlines()
            if (m := MARKER.match(line.strip()))]


@pytest.mark.parametrize("name", sorted(_markers.BLOCKS))
def test_every_block_is_in_its_file_once_and_holds_figures(name):
    relative, script = _markers.BLOCKS[name]
    assert (ROOT / script).is_file() and Path(script).stem == name
    body = _markers.read_block((ROOT / relative).read_text(encoding="utf-8"), name)
    assert re.search(r"\d", body) and body.strip().startswith("## "), f"{relative}: block {name} has no figures"


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_marker_in_the_docs_is_a_registered_block_of_that_file(path):
    relative = path.relative_to(ROOT).as_posix()
    found = marker_lines(path)
    assert sorted({name for name, _ in found}) == sorted(n for n, (f, _s) in _markers.BLOCKS.items() if f == relative)
    assert len(found) == 2 * len({name for name, _ in found})


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_every_benchmark_script_writes_its_block_with_write(script):
    """Each script is in the table, takes --write and hands its report to write_block."""
    assert script.stem in _markers.BLOCKS, f"{script.name} writes no block of benchmarks/*.md"
    text = script.read_text(encoding="utf-8")
    assert '"--write"' in text and f'write_block("{script.stem}", ' in text


TEXT = """# Results

Prose before.

<!-- one:begin -->
## One
old figure 1
<!-- one:end -->

Prose between, dated.

<!-- two:begin -->
## Two
old figure 2
<!-- two:end -->
Prose after.
"""


def test_replace_block_replaces_only_its_block():
    new = _markers.replace_block(TEXT, "one", "## One\nnew figure 1\n")
    assert new == TEXT.replace("old figure 1", "new figure 1")
    assert _markers.read_block(new, "one") == "## One\nnew figure 1"
    assert _markers.read_block(new, "two") == "## Two\nold figure 2"
    assert _markers.replace_block(new, "one", "## One\nnew figure 1") == new  # idempotent


@pytest.mark.parametrize("text, message", [
    (TEXT.replace("<!-- one:end -->\n", ""), "found 1 begin and 0 end lines"),
    (TEXT + "<!-- one:begin -->\n<!-- one:end -->\n", "found 2 begin and 2 end lines"),
    (TEXT.replace("<!-- one:begin -->", "<!-- x -->").replace("<!-- one:end -->", "<!-- one:begin -->")
     .replace("<!-- x -->", "<!-- one:end -->"), "in the wrong order"),
])
def test_a_missing_doubled_or_reversed_block_is_refused_naming_the_file(text, message):
    with pytest.raises(ValueError, match=f"^RESULTS.md: expected one block <!-- one:begin --> .*{message}"):
        _markers.replace_block(text, "one", "x", where="RESULTS.md")


def test_a_new_text_holding_a_marker_is_refused():
    with pytest.raises(ValueError, match="holds a marker line"):
        _markers.replace_block(TEXT, "one", "## One\n<!-- two:end -->\n")


def test_write_block_rewrites_that_block_of_its_file_and_nothing_else(tmp_path, capsys):
    results = ROOT / "benchmarks" / "RESULTS.md"
    (tmp_path / "benchmarks").mkdir()
    copy = tmp_path / "benchmarks" / "RESULTS.md"
    copy.write_text(results.read_text(encoding="utf-8"), encoding="utf-8")
    before = copy.read_text(encoding="utf-8")
    assert _markers.write_block("bench_cli", "## Start-up\n\n| a | 1 |", root=tmp_path) == copy
    after = copy.read_text(encoding="utf-8")
    assert _markers.read_block(after, "bench_cli") == "## Start-up\n\n| a | 1 |"
    begin, end = _markers.markers("bench_cli")
    assert after.split(begin)[0] == before.split(begin)[0] and after.split(end)[1] == before.split(end)[1]
    assert capsys.readouterr().out == "wrote block bench_cli of benchmarks/RESULTS.md\n"


def test_a_report_prints_each_line_and_keeps_it(capsys):
    out = _markers.Report()
    out("## Title\n")
    out("| a | 1 |")
    out()
    assert capsys.readouterr().out == "## Title\n\n| a | 1 |\n\n"
    assert out.text() == "## Title\n\n| a | 1 |"
