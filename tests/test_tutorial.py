"""The tutorial notebook (docs/tutorial/tutorial.ipynb, issue 14) runs from top to bottom in
a fresh kernel: python-control systems -> certificate (its HTML display) -> simulation ->
DataFrames -> report, and its first cell does all of it in at most ten lines.  Its loop
shows the tool at its best (issue 24): well damped, a tight certified bound, a clear
trade-off of threshold against spikes and bound."""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

pytestmark = pytest.mark.e2e  # the notebook in a fresh kernel

NOTEBOOK = Path(__file__).resolve().parent.parent / "docs" / "tutorial" / "tutorial.ipynb"
MAX_LINES = 10  # the "in at most ten lines"


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    workdir = tmp_path_factory.mktemp("tutorial")
    NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(workdir)}}).execute()
    return nb, workdir


def _result(nb, source: str, *, exact: bool = False):
    """The execute_result of the one code cell whose source is (or starts with) ``source``."""
    cells = [c for c in nb.cells if c.cell_type == "code"
             and (c.source.strip() == source if exact else c.source.startswith(source))]
    assert len(cells) == 1, source
    [out] = [o for o in cells[0].outputs if o.output_type == "execute_result"]
    return out


def _stdout(nb, source: str) -> str:
    """What the one code cell starting with ``source`` printed."""
    cells = [c for c in nb.cells if c.cell_type == "code" and c.source.startswith(source)]
    assert len(cells) == 1, source
    return "".join(o.text for o in cells[0].outputs if o.output_type == "stream" and o.name == "stdout")


def test_the_loop_is_well_damped_with_a_tight_bound_and_a_clear_trade_off(executed):
    """Damping at least 0.5 (the first tutorial loop had 0.035); the certified bound on limsup
    |x_p| at the smallest threshold at most a fifth of the initial deviation (0.1; it was
    1.75 rad) and within a factor 10 of the window maximum simulated; a larger threshold
    spikes less and is certified to a bound larger in proportion."""
    nb, _ = executed
    damping = float(re.search(r"smallest damping ratio: ([\d.]+)", _stdout(nb, "err = loop.error_system()"))[1])
    assert damping >= 0.5
    rows = [tuple(float(x) for x in m.groups()) for m in re.finditer(
        r"^Delta = (\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)$", _stdout(nb, "trade = run.to_frame()"), re.M)]
    assert [r[0] for r in rows] == [0.001, 0.003, 0.01]
    deltas, rates, window_max, bounds, conservatism = zip(*rows)
    assert bounds[0] <= 0.1 / 5
    assert all(1 <= c <= 10 for c in conservatism), conservatism  # the bound holds, and not by far
    assert list(rates) == sorted(rates, reverse=True) and rates[0] > 2 * rates[-1]
    for d, b in zip(deltas, bounds):
        assert b / d == pytest.approx(bounds[0] / deltas[0], rel=1e-6)  # the E-box bound: linear in Delta


def test_the_first_cell_certifies_simulates_and_reports_in_ten_lines(executed):
    nb, workdir = executed
    first = next(c for c in nb.cells if c.cell_type == "code")
    lines = [ln for ln in first.source.splitlines() if ln.strip() and not ln.strip().startswith("#")]
    assert len(lines) <= MAX_LINES, lines
    assert sum("control.ss(" in ln for ln in lines) == 3  # three python-control systems
    assert (workdir / "pendulum_report.html").read_text().lower().startswith("<!doctype html>")


def test_the_notebook_shows_the_certificate_and_the_simulation_as_html(executed):
    nb, _ = executed
    for source, badge in (("cert", "certified"), ("run", "sound")):
        html = _result(nb, source, exact=True).data["text/html"]
        assert html.startswith('<div id="spikecert-') and "<svg" in html
        assert f">{badge}</span>" in html.replace("CERTIFIED", "certified")
    assert not [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]


def test_the_tables_are_dataframes(executed):
    nb, _ = executed
    for source in ("cert.to_frame()", "run.to_frame()", "per_ic = run.to_frame"):
        html = _result(nb, source).data["text/html"]
        assert "<table" in html and "dataframe" in html
