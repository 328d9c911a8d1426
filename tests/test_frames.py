"""Tidy tables (spikecert/frames.py, issue 14): Certificate.to_frame, StudyRun.to_frame and
to_xarray hold real floats (inf, nan; never the JSON's "inf" strings) equal to the result
objects' own numbers, named by the plant's state names."""

from __future__ import annotations

import math
import sys

import numpy as np
import pandas as pd
import pytest

from spikecert.errors import SpikecertError
from spikecert.frames import certificate_frame, run_frame
from spikecert.spec import load_spec


def test_the_bounds_frame_is_the_certificate_per_case(pendulum_results):
    _loop, cert, _run = pendulum_results
    df = cert.to_frame()
    assert list(df["case"]) == [b.label for b in cert.bounds] == ["continuous", "Delta = 0.01", "Delta = 0.03"]
    for col in ("delta", "ultimate_bound_xp", "envelope_c", "envelope_sigma", "envelope_b", "min_interspike_time",
                "max_spike_rate"):
        assert df[col].dtype == np.float64, col
    assert math.isnan(df["delta"][0]) and list(df["delta"][1:]) == [0.01, 0.03]
    for row, b in zip(df.itertuples(), cert.bounds):
        assert row.ultimate_bound_xp == b.ultimate_bound_xp and row.envelope_c == b.envelope.c
        if b.min_interspike_time is not None:
            assert row.min_interspike_time == min(min(r) for r in b.min_interspike_time)
    checks = cert.to_frame("checks")
    assert list(checks["id"]) == [c.id for c in cert.checks] and checks["margin"].dtype == np.float64


def test_infinite_and_missing_values_are_floats_not_strings(examples_dir):
    """A spec with no certified bound: inf and nan stay numeric (the JSON writes "inf")."""
    from spikecert.certify import certify

    cert = certify(load_spec(examples_dir / "failing" / "decoder_hurwitz.toml"))
    df = certificate_frame(cert)
    assert all(df[c].dtype == np.float64 for c in ("ultimate_bound_xp", "envelope_c", "min_interspike_time"))
    assert not any(isinstance(v, str) for v in df["ultimate_bound_xp"])
    inf_json = cert.to_dict()["bounds"]
    assert inf_json  # the document still exists; the frame is what is numeric


def test_the_run_frames_are_the_batch_results(pendulum_results, pendulum):
    _loop, _cert, run = pendulum_results
    _build, ics = pendulum
    cases = run.to_frame()
    assert list(cases["case"]) == [r.label for r in run.runs]
    for row, r in zip(cases.itertuples(), run.runs):
        assert row.mean_window_max == r.batch.mean_window_max_norm and row.status == r.status
        assert row.envelope_violations == r.batch.envelope_violations == 0
    per_ic = run.to_frame("initial_conditions")
    assert len(per_ic) == len(run.runs) * len(ics)
    assert list(per_ic.columns[:4]) == ["case", "initial_condition", "x_p0[angle]", "x_p0[rate]"]
    for k, r in enumerate(run.runs):
        part = per_ic[per_ic["case"] == r.label]
        np.testing.assert_array_equal(part["window_max_norm"], r.batch.window_max_norms)
        np.testing.assert_array_equal(part[["x_p0[angle]", "x_p0[rate]"]].to_numpy(), ics)
        if not r.batch.continuous:
            np.testing.assert_array_equal(part["spike_rate"], r.batch.spike_rates)
            assert (part["spike_count"] == np.asarray(r.batch.spike_counts).reshape(3, -1).sum(axis=1)).all()
        else:
            assert part["spike_rate"].isna().all()


def test_the_xarray_view_has_cases_by_initial_conditions(pendulum_results, pendulum):
    _loop, _cert, run = pendulum_results
    _build, ics = pendulum
    ds = run.to_xarray()
    assert ds["window_max_norm"].dims == ("case", "initial_condition")
    assert list(ds["case"].values) == [r.label for r in run.runs] and list(ds["state"].values) == ["angle", "rate"]
    np.testing.assert_array_equal(ds["x_p0"].values, ics)
    np.testing.assert_array_equal(ds["window_max_norm"].sel(case="Delta = 0.01").values,
                                  run.runs[1].batch.window_max_norms)
    assert ds.attrs["status"] == run.status


def test_unknown_tables_and_a_missing_extra_say_what_to_do(pendulum_results, monkeypatch):
    _loop, cert, run = pendulum_results
    with pytest.raises(ValueError, match="unknown table 'bound': expected one of bounds, checks"):
        certificate_frame(cert, "bound")
    with pytest.raises(ValueError, match="unknown table 'ics': expected one of cases, initial_conditions"):
        run_frame(run, "ics")
    monkeypatch.setitem(sys.modules, "pandas", None)  # `import pandas` fails as when it is not installed
    monkeypatch.setitem(sys.modules, "xarray", None)
    for call, what, package in ((lambda: cert.to_frame(), r"Certificate\.to_frame\(\)", "pandas"),
                                (lambda: run.to_frame(), r"StudyRun\.to_frame\(\)", "pandas"),
                                (lambda: run.to_xarray(), r"StudyRun\.to_xarray\(\)", "xarray")):
        with pytest.raises(ImportError, match=rf"^{what} needs {package}, an optional dependency .*: "
                                              r"pip install 'spikecert\[data\]'$") as info:
            call()
        assert isinstance(info.value, SpikecertError)  # the CLI's exit 2
    monkeypatch.undo()
    assert isinstance(pd.DataFrame(), pd.DataFrame)
