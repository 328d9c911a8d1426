"""The sweep page (spikecert/reports/sweep.py) and ``spikecert report --from-sweep``.

The tables are synthetic: a 2-D grid omega_f x delta (one continuous and one spiking case
per point) with a point that failed to run, a point that is not certified and an infinite
dwell time, written as Parquet (with the sweep metadata) and as CSV (without).
"""

from __future__ import annotations

import hashlib
import html as html_lib
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tiers import examples

from spikecert import __version__
from spikecert.cli import main
from spikecert.errors import SpecError
from spikecert.reports.html import fmt
from spikecert.reports.sweep import (
    METADATA_KEY,
    SIMULATED_COLUMNS,
    pareto_front,
    read_sweep_table,
    render_sweep_report,
)

pd = pytest.importorskip("pandas")
pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

OMEGAS = [1.0, 2.0, 5.0, 10.0]
DELTAS = [0.001, 0.01, 0.1]
FAILED = (5.0, 0.01)  # this point did not run
NOT_CERTIFIED = (10.0, 0.1)
ERROR = "SolverError: the LMI solve failed at omega_f = 5"


def sweep_frame(*, simulate: bool = True, two_d: bool = True) -> tuple[pd.DataFrame, dict]:
    """One row per (grid point, case), the columns of `spikecert sweep`; bound and rate
    drawn at random (seeded) so that some points are dominated."""
    rng = np.random.default_rng(7)
    grid = [(w, d) for w in OMEGAS for d in DELTAS] if two_d else [(None, d) for d in DELTAS]
    rows = []
    for point, (w, d) in enumerate(grid):
        bound, rate = float(d * rng.uniform(1, 30)), float(rng.uniform(1, 30) / d)
        for continuous in (True, False):
            r: dict = dict(point=point)
            if w is not None:
                r["omega_f"] = w
            r.update(delta=math.nan if continuous else d, case="continuous" if continuous else f"Delta = {d:g}",
                     continuous=continuous)
            if (w, d) == FAILED:
                r.update(verdict="", certified=False, bounds_certified=False, failed_checks="",
                         ultimate_bound=math.nan, envelope_c=math.nan, envelope_sigma=math.nan,
                         envelope_b=math.nan, dwell_time=math.nan, error=ERROR)
            elif (w, d) == NOT_CERTIFIED:
                r.update(verdict="not_certified", certified=False, bounds_certified=False,
                         failed_checks="lmi_feasible,decoder_hurwitz", ultimate_bound=math.nan,
                         envelope_c=math.nan, envelope_sigma=math.nan, envelope_b=math.nan, dwell_time=math.nan,
                         error="")
            else:
                ub = 0.002 if continuous else bound
                r.update(verdict="certified", certified=True, bounds_certified=True, failed_checks="",
                         ultimate_bound=ub, envelope_c=2.5, envelope_sigma=0.4 * (w or 1.0), envelope_b=ub,
                         dwell_time=math.inf if continuous else d / 7, error="")
            if simulate:
                ran = (w, d) != FAILED
                r.update(mean_spike_rate=rate if ran and not continuous else (0.0 if ran else math.nan),
                         mean_window_max=(r["ultimate_bound"] / 4 if math.isfinite(r["ultimate_bound"]) else 0.3)
                         if ran else math.nan,
                         worst_window_max=0.1 if ran else math.nan, worst_margin=0.05 if ran else math.nan,
                         envelope_violations=0, conservatism=4.0 if ran else math.nan,
                         validation=("sound" if r["bounds_certified"] else "unvalidated") if ran else "",
                         n_ics=5 if ran else 0)
            rows.append(r)
    axes = ([dict(name="omega_f", values=OMEGAS)] if two_d else []) + [dict(name="delta", values=DELTAS)]
    meta = dict(format="spikecert.sweep", version=1, spec="examples/cart_pendulum.toml", spec_sha256="5e" * 32,
                axes=axes, simulate=simulate, spikecert=__version__)
    return pd.DataFrame(rows), meta


def write_parquet(df: pd.DataFrame, meta: dict | None, path):
    table = pa.Table.from_pandas(df, preserve_index=False)
    if meta is not None:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                               METADATA_KEY.encode(): json.dumps(meta).encode()})
    pq.write_table(table, path)
    return path


@pytest.fixture
def tables(tmp_path):
    df, meta = sweep_frame()
    return (write_parquet(df, meta, tmp_path / "results.parquet"), df.to_csv(tmp_path / "results.csv", index=False)
            or tmp_path / "results.csv", df, meta)


@pytest.fixture(scope="module")
def parquet_page(tmp_path_factory) -> str:
    """The page of the Parquet table of :func:`tables`, rendered once for the tests that only read it."""
    df, meta = sweep_frame()
    return render_sweep_report(*read_sweep_table(write_parquet(df, meta, tmp_path_factory.mktemp("sweep")
                                                               / "results.parquet")))


def brute_front(bound, rate) -> np.ndarray:
    b, r = np.asarray(bound, float), np.asarray(rate, float)
    out = np.zeros(b.size, bool)
    for i in range(b.size):
        if np.isnan(b[i]) or np.isnan(r[i]):
            continue
        out[i] = not any(not (np.isnan(b[j]) or np.isnan(r[j])) and b[j] <= b[i] and r[j] <= r[i]
                         and (b[j] < b[i] or r[j] < r[i]) for j in range(b.size))
    return out


def expected_front_points(df: pd.DataFrame) -> set[int]:
    """The brute-force front over the spiking cases that ran with a certified bound and a rate."""
    spk = df[(~df["continuous"]) & (df["error"] == "") & df["bounds_certified"]
             & np.isfinite(df["ultimate_bound"]) & (df["mean_spike_rate"] > 0)]
    mask = brute_front(spk["ultimate_bound"], spk["mean_spike_rate"])
    return set(spk["point"][mask].astype(int))


def table_rows(page: str, table_id: str) -> tuple[list[str], list[list[str]]]:
    """(header, rows of cell texts) of the table with ``table_id``."""
    part = page[page.index(f'id="{table_id}"'):]
    part = part[:part.index("</table>")]
    header = [html_lib.unescape(re.sub("<[^>]+>", "", h)) for h in re.findall(r"<th[^>]*>(.*?)</th>", part)]
    rows = [[html_lib.unescape(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row, flags=re.S)]
            for row in re.findall(r"<tr[^>]*>(.*?)</tr>", part.split("<tbody>", 1)[1], flags=re.S)]
    return header, rows


# --------------------------------------------------------------------------- the front


finite_or_not = st.sampled_from([0.0, 1.0, 2.0, 3.0, math.inf, math.nan]) | st.floats(0, 10)


@settings(max_examples=examples(300), deadline=None)
@given(st.lists(st.tuples(finite_or_not, finite_or_not), max_size=40))
def test_pareto_front_is_the_brute_force_front(points):
    bound = [p[0] for p in points]
    rate = [p[1] for p in points]
    np.testing.assert_array_equal(pareto_front(bound, rate), brute_front(bound, rate))


def test_pareto_front_keeps_ties_and_drops_nan():
    bound = [1.0, 1.0, 2.0, 0.5, math.nan, 1.0, 3.0]
    rate = [2.0, 2.0, 1.0, 5.0, 0.1, 3.0, 1.0]
    assert pareto_front(bound, rate).tolist() == [True, True, True, True, False, False, False]
    assert pareto_front([], []).tolist() == []
    with pytest.raises(ValueError, match="differ in length"):
        pareto_front([1.0], [1.0, 2.0])


# --------------------------------------------------------------------------- reading


def test_parquet_and_csv_read_back_the_same_rows(tables):
    parquet, csv_path, df, meta = tables
    a, meta_a = read_sweep_table(parquet)
    b, meta_b = read_sweep_table(csv_path)
    assert meta_a.from_metadata and meta_a.spec_sha256 == meta["spec_sha256"] and meta_a.simulate
    assert not meta_b.from_metadata and meta_b.spec is None and meta_b.simulate
    assert meta_a.axes == meta_b.axes == (("omega_f", tuple(OMEGAS)), ("delta", tuple(DELTAS)))
    for frame in (a, b):
        assert frame["continuous"].dtype == bool and frame["n_ics"].dtype.kind == "i"
        assert (frame["error"] != "").sum() == 2  # both cases of the failed point
        assert np.isinf(frame["dwell_time"]).sum() == 10  # the continuous case of the 10 certified points
    pd.testing.assert_frame_equal(a[list(df.columns)], b[list(df.columns)], check_dtype=False)


def test_a_missing_column_is_a_spec_error_naming_the_file_and_the_column(tmp_path):
    df, meta = sweep_frame()
    path = write_parquet(df.drop(columns=["ultimate_bound"]), meta, tmp_path / "no_bound.parquet")
    with pytest.raises(SpecError, match=r"no_bound\.parquet: column 'ultimate_bound': is missing"):
        read_sweep_table(path)
    csv_path = tmp_path / "no_rate.csv"
    df.drop(columns=["mean_spike_rate"]).to_csv(csv_path, index=False)
    with pytest.raises(SpecError, match=r"no_rate\.csv: column 'mean_spike_rate': is missing \(the sweep simulated\)"):
        read_sweep_table(csv_path)
    path = write_parquet(df.drop(columns=["omega_f"]), meta, tmp_path / "no_axis.parquet")
    with pytest.raises(SpecError, match=r"no_axis\.parquet: column 'omega_f': is missing \(a swept axis\)"):
        read_sweep_table(path)
    assert set(SIMULATED_COLUMNS) <= set(df.columns)


@pytest.mark.parametrize("change, match", [
    (dict(format="spikecert.certificate"), r"format: is not a spikecert sweep"),
    (dict(version=2), r"version: is a sweep format version this spikecert cannot read"),
    (dict(axes="omega_f"), r"axes: is malformed"),
])
def test_unknown_format_or_version_is_a_spec_error(tmp_path, change, match):
    df, meta = sweep_frame()
    path = write_parquet(df, {**meta, **change}, tmp_path / "other.parquet")
    with pytest.raises(SpecError, match=r"other\.parquet: metadata 'spikecert\.sweep'\." + match):
        read_sweep_table(path)


def test_malformed_values_are_spec_errors(tmp_path):
    df, _ = sweep_frame()
    bad = df.astype({"ultimate_bound": object})
    bad.loc[3, "ultimate_bound"] = "large"
    bad.to_csv(tmp_path / "word.csv", index=False)
    with pytest.raises(SpecError, match=r"word\.csv: column 'ultimate_bound': is not a number.*'large'"):
        read_sweep_table(tmp_path / "word.csv")
    bad = df.copy()
    bad.loc[1, "verdict"] = "maybe"
    bad.to_csv(tmp_path / "verdict.csv", index=False)
    with pytest.raises(SpecError, match=r"verdict\.csv: column 'verdict': has an unknown value.*'maybe'"):
        read_sweep_table(tmp_path / "verdict.csv")
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(SpecError, match=r"binary\.csv: is neither Parquet nor UTF-8"):
        read_sweep_table(tmp_path / "binary.csv")
    with pytest.raises(SpecError, match=r"absent\.parquet: cannot be read"):
        read_sweep_table(tmp_path / "absent.parquet")


def test_parquet_without_pyarrow_says_what_to_install(tables, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "pyarrow.parquet", None)
    with pytest.raises(ImportError, match=r"pip install 'spikecert\[sweep\]'"):
        read_sweep_table(tables[0])


# --------------------------------------------------------------------------- the page


def test_page_is_one_self_contained_document_with_its_plots(parquet_page):
    page = parquet_page
    assert page.count("<!DOCTYPE html>") == 1 and page.rstrip().endswith("</html>") and page.count("<html") == 1
    assert page.count("<svg ") == 3  # trade-off, two heat maps (bound, rate)
    assert 'id="plot-tradeoff"' in page and 'id="heatmaps"' in page
    assert 'id="plot-heat-ultimate_bound-0"' in page and 'id="plot-heat-mean_spike_rate-0"' in page
    assert "not certified / no value" in page and "point failed (error)" in page  # the heat-map legend
    assert not re.search(r'(src|href)="(https?:)?//', page) and "<link" not in page and "<script src" not in page
    assert "5e" * 32 in page and "examples/cart_pendulum.toml" in page
    assert "12 grid point(s), 24 row(s)" in page and "1 failed point(s)" in page


def test_the_heat_maps_are_only_for_a_2d_grid(tmp_path):
    df, meta = sweep_frame(two_d=False)
    page = render_sweep_report(*read_sweep_table(write_parquet(df, meta, tmp_path / "one_d.parquet")))
    assert 'id="heatmaps"' not in page and "heat-" not in page
    assert page.count("<svg ") == 1
    assert "Coloured by delta (only Δ is swept)" in page


def test_the_pareto_table_is_the_brute_force_front(tables, parquet_page):
    _, _, df, _ = tables
    page = parquet_page
    header, rows = table_rows(page, "pareto-table")
    assert header[:3] == ["point", "omega_f", "delta"]
    listed = [int(r[0]) for r in rows]
    expected = expected_front_points(df)
    assert len(listed) == len(set(listed)) and set(listed) == expected
    assert 0 < len(expected) < 10  # the data has dominated points: the test can fail
    rates = [float(df.loc[(df["point"] == p) & ~df["continuous"], "mean_spike_rate"].iloc[0]) for p in listed]
    assert rates == sorted(rates)
    nc = df[(df["point"] == OMEGAS.index(NOT_CERTIFIED[0]) * 3 + DELTAS.index(NOT_CERTIFIED[1]))]
    assert int(nc["point"].iloc[0]) not in listed


def test_failed_points_are_listed_with_their_error(tables):
    page = render_sweep_report(*read_sweep_table(tables[1]))  # from CSV: no metadata
    part = page[page.index('id="failed-points"'):page.index("</ol>", page.index('id="failed-points"'))]
    point = OMEGAS.index(FAILED[0]) * 3 + DELTAS.index(FAILED[1])
    assert f"point {point} (omega_f = 5, delta = 0.01)" in part
    assert html_lib.escape(ERROR) in part and part.count("<li>") == 1
    assert "a CSV table carries no metadata" in page


def test_the_rows_table_shows_the_numbers_of_the_table(tables, parquet_page):
    parquet, _, df, _ = tables
    page = parquet_page
    header, rows = table_rows(page, "rows-table")
    assert len(rows) == len(df) and "Every row of the table, 24." in page
    col = {h: k for k, h in enumerate(header)}
    by_key = {(int(r["point"]), r["case"]): r for _, r in df.iterrows()}
    for cells in rows:
        r = by_key[(int(cells[col["point"]]), cells[col["case"]])]
        for name, value in (("ultimate bound |x_p|", r["ultimate_bound"]), ("dwell time [s]", r["dwell_time"]),
                            ("mean rate [1/s]", r["mean_spike_rate"]), ("σ", r["envelope_sigma"])):
            want = "—" if math.isnan(value) else str(fmt(value))
            assert cells[col[name]] == html_lib.unescape(want), (name, cells)
        assert cells[col["error"]] == html_lib.escape(r["error"]) or cells[col["error"]] == r["error"]
    assert sum(c[col["dwell time [s]"]] == "∞" for c in rows) == 10
    page_short = render_sweep_report(*read_sweep_table(parquet), max_rows=5)
    assert len(table_rows(page_short, "rows-table")[1]) == 5 and "The first 5 of 24 rows" in page_short


def test_not_simulated_draws_the_bound_against_delta_and_says_why(tmp_path):
    df, meta = sweep_frame(simulate=False)
    page = render_sweep_report(*read_sweep_table(write_parquet(df, meta, tmp_path / "cert_only.parquet")))
    assert "Not simulated: the sweep measured no spike rate" in page
    assert "pareto-table" not in page and "no front of (bound, rate)" in page
    assert page.count("<svg ") == 2  # trade-off against delta and one heat map (bound)
    assert "threshold Δ of the case" in page


# --------------------------------------------------------------------------- the CLI


def run_cli(capsys, *args) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_writes_the_page_and_exits_0(tables, tmp_path, capsys):
    out = tmp_path / "sweep.html"
    code, stdout, err = run_cli(capsys, "report", "--from-sweep", tables[0], "-o", out)
    assert code == 0, err
    assert out.read_text(encoding="utf-8").count("<svg ") == 3
    assert f"sweep of 12 point(s), 1 failed; wrote {out}" in stdout
    code, stdout, err = run_cli(capsys, "report", "--from-sweep", tables[1], "-o", "-")
    assert code == 0 and stdout.startswith("<!DOCTYPE html>") and stdout.rstrip().endswith("</html>")
    assert "wrote standard output" in err


@pytest.mark.parametrize("extra, match", [
    (("--delta", "0.1"), "--delta: cannot be combined with --from-sweep"),
    (("--no-simulate",), "--no-simulate: cannot be combined with --from-sweep"),
    (("--from-json", "c.json"), "--from-json: cannot be combined with --from-sweep"),
])
def test_cli_refuses_options_that_do_not_apply_to_a_sweep(tables, tmp_path, capsys, extra, match):
    out = tmp_path / "no.html"
    code, _, err = run_cli(capsys, "report", "--from-sweep", tables[0], "-o", out, *extra)
    assert code == 2 and match in err and not out.exists()


def test_cli_bad_table_is_exit_2_naming_the_file(tmp_path, capsys):
    df, meta = sweep_frame()
    bad = write_parquet(df, {**meta, "version": 9}, tmp_path / "future.parquet")
    out = tmp_path / "no.html"
    code, _, err = run_cli(capsys, "report", "--from-sweep", bad, "-o", out)
    assert code == 2 and f"{bad}: metadata 'spikecert.sweep'.version" in err and not out.exists()
    code, _, err = run_cli(capsys, "report", "-o", out)
    assert code == 2 and "SPEC: is required" in err


def test_cli_parquet_without_pyarrow_is_exit_2_with_the_pip_line(tables, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "pyarrow.parquet", None)
    out = tmp_path / "no.html"
    code, _, err = run_cli(capsys, "report", "--from-sweep", tables[0], "-o", out)
    assert code == 2 and not out.exists()
    assert err.startswith(f"spikecert report: error: {tables[0]}: reading a Parquet sweep table needs pyarrow")
    assert err.endswith("pip install 'spikecert[sweep]'\n") and err.count("\n") == 1


def test_cli_checks_a_spec_given_against_the_sweep(tables, tmp_path, tiny_spec, capsys):
    out = tmp_path / "sweep.html"
    code, _, err = run_cli(capsys, "report", tiny_spec, "--from-sweep", tables[0], "-o", out)
    assert code == 2 and "sha256 differs" in err and not out.exists()
    df, meta = sweep_frame()
    sha = hashlib.sha256(tiny_spec.read_bytes()).hexdigest()
    ok = write_parquet(df, {**meta, "spec_sha256": sha}, tmp_path / "same.parquet")
    assert run_cli(capsys, "report", tiny_spec, "--from-sweep", ok, "-o", out, "--quiet")[0] == 0
    code, _, _ = run_cli(capsys, "report", tiny_spec, "--from-sweep", tables[1], "-o", out, "--quiet")  # CSV
    assert code == 0 and sha in out.read_text(encoding="utf-8")  # the page names the spec given


def test_a_grid_without_delta_gets_one_heat_map_per_spiking_case(tmp_path):
    """Axes omega_f x gain with the spec's two thresholds at every point: one heat map per
    threshold and quantity, and one trade-off panel per axis."""
    df, meta = sweep_frame()
    rows = []
    for point, (w, g) in enumerate([(w, g) for w in (1.0, 2.0) for g in (0.5, 4.0)]):
        for k, r in enumerate(df[df["point"].isin([0, 1])].to_dict("records")[1::2]):
            rows.append({**r, "point": point, "omega_f": w, "gain": g, "ultimate_bound": r["ultimate_bound"] * g,
                         "case": f"Delta = {DELTAS[k]:g}", "delta": DELTAS[k]})
        rows.append({**df.iloc[0].to_dict(), "point": point, "omega_f": w, "gain": g})
    frame = pd.DataFrame(rows)[["point", "omega_f", "gain", *[c for c in df.columns if c not in ("point", "omega_f")]]]
    meta = {**meta, "axes": [dict(name="omega_f", values=[1.0, 2.0]), dict(name="gain", values=[0.5, 4.0])]}
    page = render_sweep_report(*read_sweep_table(write_parquet(frame, meta, tmp_path / "gain.parquet")))
    assert re.findall(r'id="plot-(heat-[\w-]+)"', page) == [
        "heat-ultimate_bound-0", "heat-ultimate_bound-1", "heat-mean_spike_rate-0", "heat-mean_spike_rate-1"]
    assert "certified ultimate bound |x_p|, Delta = 0.001" in page and "coloured by gain" in page
    assert "coloured by omega_f" in page and page.count("<svg ") == 5


@pytest.mark.parametrize("suffix", [".parquet", pytest.param(".csv", marks=pytest.mark.slow)])  # CSV: same sweep
def test_the_page_of_a_real_sweep(tmp_path, suffix):
    """`spikecert sweep` -> `report --from-sweep`: the table the sweep writes, in both formats,
    is read back with its metadata and its 2-D grid drawn as heat maps."""
    from spikecert.sweep.results import read_sweep

    spec = Path(__file__).resolve().parents[1] / "sweep" / "data" / "small_loop.toml"
    table = tmp_path / f"sweep{suffix}"
    assert main(["sweep", str(spec), "--grid", "wf=10,20", "--grid", "delta=0.01,0.03", "--jobs", "1", "--quiet",
                 "--out", str(table)]) == 0
    df, meta = read_sweep_table(table)
    written, written_meta = read_sweep(table)
    assert list(df["point"]) == list(written["point"]) and meta.spec == written_meta["spec"]
    assert [name for name, _values in meta.axes] == ["wf", "delta"] and meta.from_metadata
    page = tmp_path / "sweep.html"
    assert main(["report", "--from-sweep", str(table), "-o", str(page), "--quiet"]) == 0
    html = page.read_text()
    assert html.lower().startswith("<!doctype html>") and html.count("<svg") >= 2 and "Pareto" in html


# --------------------------------------------------------------------------- banner and heat-map labels (issue 24)


def test_the_page_opens_with_a_verdict_banner_counting_points(parquet_page):
    """10 of the 12 points certified, one not certified, one failed to run: said first, in
    the banner, per point (a point is certified when all its cases are)."""
    page = parquet_page
    banner = page[page.index('<div class="banner'):]
    banner = " ".join(banner[:banner.index("</div>")].split())
    assert banner.startswith('<div class="banner bad" role="status" id="verdict">')
    assert "10 OF 12 POINTS CERTIFIED" in banner
    assert ("10 certified; 0 stable without a quantitative bound; 1 not certified; 1 failed to run; no simulated "
            "trajectory left its certified envelope") in banner
    assert page.index('class="banner') < page.index('<dl class="meta">')


def test_an_all_certified_sweep_says_so_and_an_unsound_point_is_counted(tmp_path):
    df, meta = sweep_frame()
    ok = df[~df["point"].isin([2, 7, 11])].copy()  # drop the failed and the uncertified points
    page = render_sweep_report(*read_sweep_table(write_parquet(ok, meta, tmp_path / "ok.parquet")))
    assert '<div class="banner ok"' in page and "ALL 9 POINTS CERTIFIED" in page
    ok.loc[ok.index[3], "validation"] = "unsound"
    page = render_sweep_report(*read_sweep_table(write_parquet(ok, meta, tmp_path / "bad.parquet")))
    assert '<div class="banner bad"' in page and "9 OF 9 POINTS CERTIFIED" in page
    assert "1 unsound (a simulated trajectory left its certified envelope)" in page


def _heat_figure(monkeypatch, df, meta):
    from spikecert.reports import plots as P
    from spikecert.reports import sweep as S

    seen = []
    real = P._svg
    monkeypatch.setattr(P, "_svg", lambda fig, name, title: seen.append(fig) or real(fig, name, title))
    S.heatmap_figure(df, S.SweepMeta.from_dict(meta), "ultimate_bound", "certified ultimate bound |x_p|", "h")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = seen[0]
    canvas = FigureCanvasAgg(fig)  # the page's figure, laid out as it was for the SVG
    canvas.draw()
    return fig, fig.axes[0], canvas.get_renderer()


def test_heat_map_labels_do_not_overlap_and_cell_values_fit_their_cells(monkeypatch, tmp_path):
    """12 x 3 cells of small values on an axis of small values: the tick labels were
    9-character values turned 45 degrees (overlapping), the cell texts like 9.36e-05 wider
    than their cells; the axes are named (a threshold axis says so)."""
    omegas = [float(v) for v in np.geomspace(1.234e-5, 0.5, 12)]
    rows = []
    for point, (w, d) in enumerate((w, d) for w in omegas for d in DELTAS):
        base = dict(point=point, omega_f=w, error="", verdict="certified", certified=True, bounds_certified=True,
                    failed_checks="", envelope_c=2.5, envelope_sigma=0.4, envelope_b=0.01, dwell_time=d / 7)
        rows.append(dict(base, delta=math.nan, case="continuous", continuous=True, ultimate_bound=0.002))
        rows.append(dict(base, delta=d, case=f"Delta = {d:g}", continuous=False, ultimate_bound=d * 9.36e-3 / w))
    meta = dict(format="spikecert.sweep", version=1, spec="x.toml", spec_sha256="5e" * 32, simulate=False,
                axes=[dict(name="omega_f", values=omegas), dict(name="delta", values=DELTAS)])
    df, sm = read_sweep_table(write_parquet(pd.DataFrame(rows), meta, tmp_path / "small.parquet"))
    fig, ax, renderer = _heat_figure(monkeypatch, df, meta)
    for ticks in (ax.get_xticklabels(), ax.get_yticklabels()):
        boxes = [t.get_window_extent(renderer) for t in ticks if t.get_visible() and t.get_text()]
        assert len(boxes) >= 3
        assert not any(a.overlaps(b) for k, a in enumerate(boxes) for b in boxes[k + 1:])
    assert all(len(t.get_text()) <= 8 for t in ax.get_xticklabels())  # "1.23e-5", not "1.234e-05"
    cell = ax.transData.transform([[1, 0]])[0, 0] - ax.transData.transform([[0, 0]])[0, 0]
    texts = [t for t in ax.texts if t.get_text()]
    assert len(texts) == 36
    assert max(t.get_window_extent(renderer).width for t in texts) < cell
    assert ax.get_xlabel() == "omega_f" and ax.get_ylabel() == "delta (threshold Δ)"
