"""spikecert.sweep.results: rows from task summaries (any order), real floats, the
Parquet and CSV files and read_sweep."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest

from spikecert.errors import SpecError
from spikecert.sweep import COLUMNS, read_sweep, write_sweep
from spikecert.sweep.grid import axes_from_grid, points
from spikecert.sweep.results import METADATA_KEY, CaseChunk, TaskResult, assemble, metadata_of
from spikecert.sweep.run import SweepPlan


def _case(label: str, continuous: bool, ultimate: float) -> dict:
    return dict(case=label, continuous=continuous, delta=math.nan if continuous else 0.01, verdict="certified",
                certified=True, bounds_certified=True, failed_checks="", ultimate_bound=ultimate, envelope_c=2.0,
                envelope_sigma=0.5, envelope_b=ultimate, dwell_time=math.nan if continuous else math.inf)


def _chunk(w: tuple[float, ...], margin: float, spiking: bool) -> CaseChunk:
    return CaseChunk(window_max_norms=w, spike_rates=tuple(10.0 for _ in w), completed=tuple(True for _ in w),
                     envelope_margins=tuple(margin for _ in w), resolution=1e-9, stops=0,
                     min_interspike=(0.5, math.inf) if spiking else None,
                     dwell_bound=(0.1, 0.1) if spiking else None, reason=None)


@pytest.fixture
def sample():
    axes = tuple(axes_from_grid(["wf=10,20", "ics=2"]))
    p = SweepPlan(axes=axes, points=tuple(points(axes)), tasks=(),
                  metadata=metadata_of("spec.toml", "ab" * 32, axes, True))
    cases = (_case("continuous", True, 0.001), _case("Delta = 0.01", False, math.inf))
    results = [  # out of order, the first point in two chunks
        TaskResult(point=0, chunk=1, cases=cases, chunks=(_chunk((3.0,), 0.2, False), _chunk((4.0,), -1.0, True)),
                   n_ics=2),
        TaskResult(point=1, chunk=0, error="SpecError: spec.toml: parameters.wf: is bad"),
        TaskResult(point=0, chunk=0, cases=cases, chunks=(_chunk((1.0,), 0.1, False), _chunk((2.0,), 0.3, True)),
                   n_ics=2),
    ]
    return assemble(p, results)


def test_rows_are_sorted_and_merged_from_chunks(sample):
    df = sample
    assert list(df.columns) == ["point", "wf", "ics", *COLUMNS]
    assert df["point"].tolist() == [0, 0, 1] and df["wf"].tolist() == [10.0, 10.0, 20.0]
    base, spiking, failed = (df.iloc[k] for k in range(3))
    assert base["mean_window_max"] == 2.0 and base["worst_window_max"] == 3.0 and base["worst_margin"] == 0.1
    assert math.isnan(base["mean_spike_rate"]) and base["validation"] == "sound" and base["n_ics"] == 2
    assert spiking["envelope_violations"] == 1 and spiking["validation"] == "unsound"
    assert spiking["mean_spike_rate"] == 10.0 and spiking["conservatism"] == math.inf / 3.0
    assert spiking["ultimate_bound"] == math.inf and isinstance(spiking["ultimate_bound"], float)
    assert base["conservatism"] == 0.001 / 2.0 and base["error"] == ""
    assert failed["error"].startswith("SpecError") and failed["case"] == "" and pd.isna(failed["certified"])
    assert math.isnan(failed["ultimate_bound"]) and pd.isna(failed["envelope_violations"])
    assert str(df["ultimate_bound"].dtype) == "float64" and str(df["envelope_violations"].dtype) == "Int64"


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_files_round_trip(sample, tmp_path, suffix):
    path = tmp_path / f"sweep{suffix}"
    write_sweep(sample, path)
    df, meta = read_sweep(path)
    pd.testing.assert_frame_equal(df, sample, check_exact=True)
    assert meta == sample.attrs[METADATA_KEY]
    assert meta["format"] == "spikecert.sweep" and meta["version"] == 1 and meta["simulate"] is True
    assert meta["axes"] == [dict(name="wf", values=[10.0, 20.0]), dict(name="ics", values=[2.0])]
    if suffix == ".parquet":
        import pyarrow.parquet as pq

        stored = json.loads(pq.read_schema(path).metadata[b"spikecert.sweep"])
        assert stored["spec_sha256"] == "ab" * 32 and stored["spec"] == "spec.toml"
    else:
        assert path.read_text().startswith("# spikecert.sweep {")


def test_a_file_that_is_not_a_sweep_is_refused(tmp_path):
    bad = tmp_path / "other.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(SpecError, match="does not begin with '# spikecert.sweep'"):
        read_sweep(bad)
    with pytest.raises(SpecError, match="unknown suffix"):
        read_sweep(tmp_path / "x.json")
