"""Plot functions: they read the typed documents, degrade to None, and emit clean inline SVG."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from report_support import synthetic_study_run

from spikecert.cases import CONTINUOUS, Envelope, Threshold
from spikecert.certify import Certificate
from spikecert.reports import plots as P
from spikecert.simulate.document import SimulationDocument


@pytest.fixture(scope="module")
def docs(paper_cert):
    """The paper certificate and a synthetic simulation, read back from their JSON forms."""
    run = synthetic_study_run(paper_cert, n_ic=6)
    return Certificate.from_dict(paper_cert.to_dict()), SimulationDocument.from_dict(run.to_dict())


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
    th = {d: Threshold.of(d, 2) for d in (1.0, 0.01, 0.1)}
    styles = P.series_styles([None, th[1.0], th[0.01], th[0.1], th[0.1]])
    assert list(styles) == [CONTINUOUS, th[0.01].key, th[0.1].key, th[1.0].key]  # ordered by threshold
    assert [s.label for s in styles.values()] == ["continuous", "Delta = 0.01", "Delta = 0.1", "Delta = 1"]
    values = list(styles.values())
    for attr in ("colour", "linestyle", "marker"):
        assert len({repr(getattr(s, attr)) for s in values}) == len(values), attr
    greys = sorted(_grey(s.colour) for s in values)
    assert min(np.diff(greys)) > 25  # distinguishable when printed in greyscale


def test_per_neuron_thresholds_are_ordered_by_their_largest_value_and_named_by_case_label():
    per_neuron = Threshold.of([[0.001, 0.05], [0.01, 0.01]])
    styles = P.series_styles([Threshold.of(0.02, 2), per_neuron])
    assert list(styles)[1:] == [Threshold.of(0.02, 2).key, per_neuron.key]
    assert styles[per_neuron.key].label == "Delta = [[0.001, 0.05], [0.01, 0.01]]"


@pytest.mark.parametrize("name", ["norm_plot", "distribution_plot"])
def test_plots_are_none_without_simulation(name, docs):
    cert, sim = docs
    fn = getattr(P, name)
    assert fn(None, cert) is None
    assert fn(dataclasses.replace(sim, runs=(), figure=()), cert) is None
    assert P.tradeoff_plot(None) is None and P.tradeoff_plot(dataclasses.replace(sim, runs=())) is None


def test_raster_is_none_without_a_spiking_figure_run(docs):
    _cert, sim = docs
    assert P.raster_plot(None) is None
    baseline_only = dataclasses.replace(sim, figure=tuple(f for f in sim.figure if f.continuous))
    assert P.pick_raster_record(baseline_only) is None
    assert P.raster_plot(baseline_only.figure[0]) is None


def test_svgs_are_inline_ready_with_unique_prefixed_ids(docs):
    cert, sim = docs
    svgs = {name: fn() for name, fn in {
        "norms": lambda: P.norm_plot(sim, cert), "raster": lambda: P.raster_plot(P.pick_raster_record(sim)),
        "tradeoff": lambda: P.tradeoff_plot(sim), "distribution": lambda: P.distribution_plot(sim, cert)}.items()}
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


def test_norm_plot_draws_the_envelope_only_when_one_was_tested(docs):
    cert, sim = docs
    with_env = P.norm_plot(sim, cert)
    bare = dataclasses.replace(sim, figure=tuple(dataclasses.replace(f, envelope=None) for f in sim.figure))
    without = P.norm_plot(bare, cert)
    assert ">certified envelope<" in with_env  # the legend entry
    assert ">certified envelope<" not in without
    assert ">ultimate bound<" in without  # needs no x0
    assert all(f">{f.label}<" in with_env for f in sim.figure)  # panel titles: the case labels


def test_norm_plot_draws_the_envelope_family(paper_cert, monkeypatch):
    """A certificate whose envelopes have further terms: the simulation document gives each
    figure record its case's whole family (the figure record stores the primary term), and
    the plot draws Envelope.at of that family, not of the primary term alone."""
    terms = ((5.0, 0.05, 2.0), (1.0, 0.01, 50.0))
    bounds = tuple(dataclasses.replace(b, envelope=Envelope(*b.envelope.as_tuple(), terms=terms))
                   for b in paper_cert.bounds)
    cert = dataclasses.replace(paper_cert, bounds=bounds)
    sim = SimulationDocument.from_dict(synthetic_study_run(cert, n_ic=3).to_dict())
    assert all(f.envelope.envelope.terms == terms for f in sim.figure)
    drawn = []
    original = Envelope.at

    def spy(self, t, x0_norm):
        value = original(self, t, x0_norm)
        drawn.append((self, np.asarray(t), x0_norm, np.asarray(value)))
        return value

    monkeypatch.setattr(Envelope, "at", spy)
    svg = P.norm_plot(sim, Certificate.from_dict(cert.to_dict()))
    assert ">certified envelope<" in svg
    assert len(drawn) == len(sim.figure)
    for env, t, x0, value in drawn:
        assert env.terms == terms
        primary = Envelope(*env.as_tuple())
        assert np.all(value <= original(primary, t, x0)) and np.any(value < original(primary, t, x0))


def test_raster_picks_smallest_threshold_within_budget_and_marks_truncation(docs):
    _cert, sim = docs
    counts = {f.threshold.uniform: f.n_spikes for f in sim.figure if f.threshold is not None}
    within = [d for d in (0.01, 0.1, 1.0) if 0 < counts[d] <= P.RASTER_SPIKE_BUDGET]
    picked = P.pick_raster_record(sim)
    assert picked is not None and picked.threshold.uniform == min(within)
    assert "embedded" not in P.raster_plot(picked)
    rec = next(f for f in sim.figure if f.threshold is not None and f.threshold.uniform == 0.1)
    cut = dataclasses.replace(rec, spike_times=tuple((pos[:3], neg[:3]) for pos, neg in rec.spike_times))
    svg = P.raster_plot(cut)
    assert "first 2000 spikes per neuron embedded" in svg
    assert re.search(r"3 of \d+ spikes", svg)
    assert 'aria-label="spike raster for Delta = 0.1"' in svg


def test_tradeoff_skips_the_baseline_point_and_draws_it_as_a_line(docs):
    _cert, sim = docs
    svg = P.tradeoff_plot(sim)
    assert "continuous baseline (measured)" in svg
    for label in ("Delta = 0.01", "Delta = 0.1", "Delta = 1"):
        assert f">{label}<" in svg


def test_distribution_counts_initial_conditions(docs):
    cert, sim = docs
    svg = P.distribution_plot(sim, cert)
    assert "6 initial conditions per run" in svg
    assert "predicted ultimate bound" in svg
    assert all(f">{r.label}<" in svg for r in sim.runs)  # the tick labels


def test_distribution_leaves_out_a_run_stopped_before_the_window(docs):
    cert, sim = docs
    stopped = dataclasses.replace(sim.runs[1], window_max_norms=np.full(6, -np.inf))  # -inf: stopped early
    svg = P.distribution_plot(dataclasses.replace(sim, runs=(sim.runs[0], stopped, *sim.runs[2:])), cert)
    assert f">{sim.runs[1].label}<" not in svg
    assert all(f">{r.label}<" in svg for r in (sim.runs[0], *sim.runs[2:]))


def _figure_of(monkeypatch, draw):
    """The matplotlib Figure a plot function serialises (its SVG is returned too)."""
    seen = []
    real = P._svg

    def keep(fig, name, title):
        seen.append(fig)
        return real(fig, name, title)

    monkeypatch.setattr(P, "_svg", keep)
    svg = draw()
    assert len(seen) == 1
    return seen[0], svg


def test_distribution_draws_the_envelope_each_window_is_certified_against(docs, monkeypatch):
    """The window [9, 10] lies inside the envelope's transient: what a window max is certified
    against is the envelope over the window for the largest initial deviation of the
    certificate, far above the limsup bound (the only bound drawn before, which every
    early window max seemed to violate)."""
    cert, sim = docs
    fig, svg = _figure_of(monkeypatch, lambda: P.distribution_plot(sim, cert))
    ax = fig.axes[0]
    r0 = float(cert.info["initial_deviation_max"])
    order = [r.label for r in sorted(sim.runs, key=lambda r: P._order(r.threshold))]
    drawn = {c.get_gid(): c for c in ax.collections if (c.get_gid() or "").startswith("window-envelope-")}
    assert len(drawn) == len(order)
    for k, label in enumerate(order):
        b = next(b for b in cert.bounds if b.label == label)
        want = max(float(b.envelope.at(t, r0)) for t in sim.window)
        assert want == P.window_envelope(b, sim.window, r0)
        segment = drawn[f"window-envelope-{k}"].get_segments()[0]
        assert segment[:, 1] == pytest.approx([want, want], rel=1e-12)
        assert want > b.ultimate_bound_xp  # the transient the window still lies in
    assert f"certified envelope over the window, |X0| ≤ {r0:.3g}" in svg
    assert "predicted ultimate bound (limsup only)" in svg


def test_a_zero_window_max_is_a_marker_on_the_axis(docs, monkeypatch):
    """A trajectory that never leaves the target (from the target itself) has window max 0,
    which a log axis cannot show: it used to vanish while the caption promised the min; it
    is a marker at the bottom of the axis, counted in the legend."""
    cert, sim = docs
    k_run = 1
    norms = np.array(sim.runs[k_run].window_max_norms)
    norms[[0, 3]] = 0.0
    norms.setflags(write=False)
    runs = list(sim.runs)
    runs[k_run] = dataclasses.replace(runs[k_run], window_max_norms=norms)
    fig, svg = _figure_of(monkeypatch, lambda: P.distribution_plot(dataclasses.replace(sim, runs=tuple(runs)), cert))
    ax = fig.axes[0]
    position = [r.label for r in sorted(sim.runs, key=lambda r: P._order(r.threshold))].index(sim.runs[k_run].label)
    markers = [line for line in ax.lines if (line.get_gid() or "").startswith("window-zero-")]
    assert [m.get_gid() for m in markers] == [f"window-zero-{position}"]
    marker = markers[0]
    assert list(marker.get_xdata()) == [position] and list(marker.get_ydata()) == [0.0]
    # y in axes coordinates: at the axis, whatever its limits, and drawn outside the clip box
    assert marker.get_transform() == ax.get_xaxis_transform() and not marker.get_clip_on()
    assert "window max 0 (2 initial condition(s)): drawn on the axis" in svg and ">2 at 0<" in svg
