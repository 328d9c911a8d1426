"""Plot functions: they read the JSON dicts, degrade to None, and emit clean inline SVG."""

from __future__ import annotations

import re

import numpy as np
import pytest
from report_support import synthetic_study_run

from spikecert.reports import plots as P


@pytest.fixture(scope="module")
def dicts(paper_cert):
    run = synthetic_study_run(paper_cert, n_ic=6)
    return paper_cert.to_dict(), run.to_dict()


def test_decimate_minmax_keeps_extremes_and_ends():
    t = np.linspace(0, 10, 200_001)
    y = 1 + np.sin(2 * np.pi * 500 * t) * np.exp(-t)  # a 500 Hz band a stride would alias
    td, yd = P.decimate_minmax(t, y, 1000)
    assert td.size <= 1002
    assert td[0] == t[0] and td[-1] == t[-1]
    assert yd.max() == y.max() and yd.min() == y.min()
    assert np.all(np.diff(td) > 0)
    # band of the last second preserved within 1 %
    late = t > 9
    assert yd[td > 9].max() == pytest.approx(y[late].max(), rel=1e-2)
    assert yd[td > 9].min() == pytest.approx(y[late].min(), rel=1e-2)


def test_decimate_minmax_leaves_short_series_alone():
    t, y = np.arange(10.0), np.arange(10.0) ** 2
    td, yd = P.decimate_minmax(t, y, 100)
    np.testing.assert_array_equal(td, t)
    np.testing.assert_array_equal(yd, y)


def _grey(hex_colour: str) -> float:
    r, g, b = (int(hex_colour[k:k + 2], 16) for k in (1, 3, 5))
    return 0.299 * r + 0.587 * g + 0.114 * b


def test_series_styles_differ_in_grey_level_line_style_and_marker():
    styles = P.series_styles([None, 1.0, 0.01, 0.1])
    assert list(styles) == ["continuous", repr(0.01), repr(0.1), repr(1.0)]  # ordered by threshold
    values = list(styles.values())
    for attr in ("colour", "linestyle", "marker"):
        assert len({repr(getattr(s, attr)) for s in values}) == len(values), attr
    greys = sorted(_grey(s.colour) for s in values)
    assert min(np.diff(greys)) > 25  # distinguishable when printed in greyscale


def test_delta_labels_and_keys():
    assert P.delta_label(None) == "continuous"
    assert P.delta_label(0.1) == "Δ = 0.1"
    assert P.delta_label([[0.1, 0.1], [0.1, 0.1]]) == "Δ = 0.1"
    assert P.delta_label([[0.1, 0.2]]) == "Δ = [0.1, 0.2]"
    assert P.delta_key(1) == P.delta_key(1.0)
    assert P.delta_key([[0.1, 0.2]]) == P.delta_key(((0.1, 0.2),))


@pytest.mark.parametrize("name", ["norm_plot", "tradeoff_plot", "distribution_plot"])
def test_plots_are_none_without_simulation(name, paper_cert):
    fn = getattr(P, name)
    assert fn(None, paper_cert.to_dict()) is None
    assert fn({"runs": []}, paper_cert.to_dict()) is None


def test_raster_is_none_without_spikes():
    assert P.raster_plot(None) is None
    sim = {"figure": [{"delta": 0.1, "times": [0, 1], "x_p_norm": [1, 1]}]}
    assert P.raster_plot(sim) is None


def test_svgs_are_inline_ready_with_unique_prefixed_ids(dicts):
    cert, sim = dicts
    svgs = {name: fn() for name, fn in {
        "norms": lambda: P.norm_plot(sim, cert), "raster": lambda: P.raster_plot(sim),
        "tradeoff": lambda: P.tradeoff_plot(sim, cert), "distribution": lambda: P.distribution_plot(sim, cert)}.items()}
    all_ids = []
    for name, svg in svgs.items():
        assert svg is not None and svg.startswith("<svg ")
        assert "<?xml" not in svg and "<!DOCTYPE" not in svg and "<metadata" not in svg
        assert 'role="img"' in svg
        ids = re.findall(r'\bid="([^"]+)"', svg)
        assert ids and all(i.startswith(f"{name}-") for i in ids)
        for ref in re.findall(r'url\(#([^)]+)\)|href="#([^"]+)"', svg):
            target = ref[0] or ref[1]
            assert target in ids, (name, target)
        all_ids += ids
    assert len(all_ids) == len(set(all_ids))


def test_norm_plot_draws_the_envelope_only_when_x0_is_known(dicts):
    cert, sim = dicts
    with_env = P.norm_plot(sim, cert)
    bare = {**sim, "figure": [{k: v for k, v in rec.items() if k != "envelope"} for rec in sim["figure"]]}
    without = P.norm_plot(bare, cert)
    assert ">certified envelope<" in with_env  # the legend entry
    assert ">certified envelope<" not in without
    assert ">ultimate bound<" in without  # needs no x0


def test_raster_picks_smallest_threshold_within_budget_and_marks_truncation(dicts):
    cert, sim = dicts
    counts = {P.delta_key(r["delta"]): int(np.sum(r["spike_counts"])) for r in sim["figure"]}
    within = [d for d in (0.01, 0.1, 1.0) if 0 < counts[P.delta_key(d)] <= P.RASTER_SPIKE_BUDGET]
    assert P.pick_raster_delta(sim) == min(within)
    assert "embedded" not in P.raster_plot(sim)
    cut = {**sim, "figure": [dict(rec, spike_times=[[s[:3] for s in ch] for ch in rec["spike_times"]])
                             if rec["delta"] == 0.1 else rec for rec in sim["figure"]]}
    svg = P.raster_plot(cut, 0.1)
    assert "first 2000 spikes per neuron embedded" in svg
    assert re.search(r"3 of \d+ spikes", svg)


def test_tradeoff_skips_the_baseline_point_and_draws_it_as_a_line(dicts):
    cert, sim = dicts
    svg = P.tradeoff_plot(sim, cert)
    assert "continuous baseline (measured)" in svg
    for label in ("Δ = 0.01", "Δ = 0.1", "Δ = 1"):
        assert label in svg


def test_distribution_counts_initial_conditions(dicts):
    cert, sim = dicts
    svg = P.distribution_plot(sim, cert)
    assert "6 initial conditions per run" in svg
    assert "predicted ultimate bound" in svg
