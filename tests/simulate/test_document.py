"""The simulation JSON document read back: SimulationDocument.from_dict(StudyRun.to_dict())."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from spikecert.cases import Threshold, case_label
from spikecert.certify import certify
from spikecert.certify.result import jsonable
from spikecert.simulate import run_study
from spikecert.simulate.document import FigureRecord, RunRecord, SimulationDocument
from spikecert.simulate.study import SIMULATION_FORMAT, SIMULATION_VERSION
from spikecert.spec import load_spec

CART = Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum.toml"
PER_NEURON = [[0.001, 0.002], [0.001, 0.0015]]


@pytest.fixture(scope="module")
def cart_run(tmp_path_factory):
    """The cart-pendulum example with a per-neuron and a uniform threshold, 2 initial
    conditions over 0.5 s: ``(study, certificate, StudyRun)``."""
    text = CART.read_text(encoding="utf-8")
    text = re.sub(r"(?m)^thresholds = .*$", f"thresholds = [{PER_NEURON}, 1e-3]", text)
    path = tmp_path_factory.mktemp("cart") / "cart_per_neuron.toml"
    path.write_text(text, encoding="utf-8")
    study = load_spec(path)
    cert = certify(study)
    return study, cert, run_study(study, cert, max_ics=2, horizon=0.5, workers=1)


@pytest.fixture(scope="module")
def saved(cart_run):
    """The document as ``simulate --json`` writes it (through the JSON text)."""
    return json.loads(json.dumps(cart_run[2].to_dict()))


def _same(a, b, where="doc"):
    """Field-by-field equality of two read documents (arrays exactly, NaN equal to NaN)."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{k}]")
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), where
    else:
        assert a == b, where


def test_a_real_simulation_reads_back_typed_and_complete(cart_run, saved):
    _study, cert, run = cart_run
    doc = SimulationDocument.from_dict(run.to_dict())
    _same(doc, SimulationDocument.from_dict(saved))  # the dict and its JSON text read the same
    assert (doc.name, doc.horizon, doc.window) == (run.name, 0.5, run.window)
    assert doc.spec_sha256 == cert.spec_sha256 and doc.options == run.options
    assert doc.validation.status == run.status and doc.validation.sound is run.sound
    assert doc.validation.trajectories == sum(r.batch.n_initial_conditions for r in run.runs) == 6
    assert len(doc.runs) == len(run.runs) == 3
    for rec, summary in zip(doc.runs, run.runs):
        assert isinstance(rec, RunRecord)
        assert rec.threshold == summary.case.threshold and rec.key == summary.case.key
        assert rec.label == summary.label == case_label(summary.case)
        assert rec.status == summary.status and rec.reason == summary.reason
        assert rec.n_initial_conditions == 2
        np.testing.assert_array_equal(rec.window_max_norms, summary.batch.window_max_norms)
        np.testing.assert_array_equal(rec.spike_rates, summary.batch.spike_rates)
        assert rec.mean_window_max_norm == summary.batch.mean_window_max_norm
        assert rec.envelope == summary.bound.envelope and rec.envelope is not None
        assert rec.envelope.terms  # the cart-pole's LTI envelope is a family: its terms read back too
        assert rec.predicted_ultimate_bound == summary.bound.ultimate_bound_xp
        assert rec.worst_margin == summary.batch.worst_margin and rec.envelope_violations == 0
        assert not rec.window_max_norms.flags.writeable
        if summary.case.continuous:
            assert rec.mean_spike_rate is None and rec.min_interspike_measured is None
        else:
            np.testing.assert_array_equal(rec.min_interspike_measured, summary.min_interspike_measured)
            np.testing.assert_array_equal(rec.min_interspike_bound_from_t0, summary.dwell_bound)
    assert doc.runs[1].threshold == Threshold.of(PER_NEURON)
    assert len(doc.figure) == 3
    for fig, (case, tr) in zip(doc.figure, run.figure):
        assert isinstance(fig, FigureRecord)
        assert fig.threshold == case.threshold and fig.label == case.label
        np.testing.assert_array_equal(fig.times, tr.times)
        np.testing.assert_array_equal(fig.x_p_norm, tr.x_p_norm)
        np.testing.assert_array_equal(fig.spike_counts, tr.spike_counts)
        assert fig.spike_counts.dtype == np.int64 and fig.n_spikes == tr.n_spikes
        for (pos, neg), (tpos, tneg) in zip(fig.spike_times, tr.spike_times):
            np.testing.assert_array_equal(pos, tpos[:fig.spikes_truncated_at])
            np.testing.assert_array_equal(neg, tneg[:fig.spikes_truncated_at])
        assert tr.envelope is not None and fig.envelope is not None
        assert fig.envelope.envelope == tr.envelope.envelope  # the family (from the case's run record)
        assert (fig.envelope.x0_norm, fig.envelope.min_margin) == (tr.envelope.x0_norm, tr.envelope.min_margin)
    assert doc.figure[0].continuous and doc.figure[0].n_spikes == 0 and doc.figure[1].n_spikes > 0


def test_a_figure_record_keeps_its_primary_term_when_its_run_has_another_envelope(saved):
    """The figure record stores the primary term only; it takes its case's family from the
    run record when the primary terms agree, and otherwise keeps its own term (sound)."""
    doc = SimulationDocument.from_dict(saved)
    assert doc.figure[1].envelope.envelope == doc.runs[1].envelope and doc.runs[1].envelope.terms
    edited = _edited(saved, lambda d: d["runs"][1]["envelope"].update(c=d["runs"][1]["envelope"]["c"] * 2))
    fig = SimulationDocument.from_dict(edited).figure[1].envelope.envelope
    assert fig.terms == () and fig.as_tuple() == doc.runs[1].envelope.as_tuple()


@pytest.mark.parametrize("change, message", [
    (dict(format="spikecert.certificate", version=2),
     "is a 'spikecert.certificate' document version 2, not 'spikecert.simulation' version"),
    (dict(version=SIMULATION_VERSION + 1),
     f"is a 'spikecert.simulation' document version {SIMULATION_VERSION + 1}, not 'spikecert.simulation' version "
     f"{SIMULATION_VERSION}"),
    (dict(format=None, version=None), "is a None document version None"),
])
def test_another_format_or_version_is_refused_naming_it(saved, change, message):
    doc = {k: v for k, v in {**saved, **change}.items() if v is not None}
    with pytest.raises(ValueError, match=re.escape(message)):
        SimulationDocument.from_dict(doc)
    assert (saved["format"], saved["version"]) == (SIMULATION_FORMAT, SIMULATION_VERSION)


def _edited(saved, edit):
    doc = copy.deepcopy(saved)
    edit(doc)
    return doc


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["runs"][1].pop("window_max_norms"), "has no 'runs[1].window_max_norms'"),
    (lambda d: d["figure"][2].pop("thresholds"), "has no 'figure[2].thresholds'"),
    (lambda d: d["runs"][0].update(worst_margin="large"), "runs[0].worst_margin is 'large', not a number"),
    (lambda d: d["runs"][2].update(case="Delta = 0.002"),
     "runs[2].case is 'Delta = 0.002', but its thresholds are 'Delta = 0.001'"),
    (lambda d: d["figure"][1].update(thresholds=[[0.001, -1.0]]), "figure[1].thresholds: "),
    (lambda d: d["validation"].update(status="fine"), "validation.status is 'fine', not one of sound"),
    (lambda d: d["figure"][1].update(spike_counts=[[1, 2]]), "figure[1].spike_counts has shape (1, 2), not (2, 2)"),
    (lambda d: d["runs"][1]["envelope"]["terms"][0].pop("sigma"), "has no 'runs[1].envelope.terms[0].sigma'"),
    (lambda d: d["runs"][1]["envelope"]["terms"][0].update(b=-1.0), "runs[1].envelope: envelope terms[0] c = "),
    (lambda d: d["runs"][1]["envelope"].update(terms={"c": 1.0}), "runs[1].envelope.terms is {'c': 1.0}, not a list"),
])
def test_a_missing_or_malformed_field_is_named_by_its_path(saved, edit, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        SimulationDocument.from_dict(_edited(saved, edit))


def test_non_finite_values_read_back_as_floats(saved):
    def edit(d):
        run = d["runs"][1]
        run["window_max_norms"][0] = jsonable(-math.inf)  # a trajectory stopped before the window
        run["worst_window_max_norm"] = jsonable(math.inf)
        run["mean_spike_rate"] = jsonable(math.nan)
        run["min_interspike_measured"][0][1] = jsonable(math.inf)  # a neuron that fired fewer than twice
        d["options"]["max_spike_rate"] = jsonable(math.inf)

    d = _edited(saved, edit)
    assert d["runs"][1]["window_max_norms"][0] == "-inf" and d["runs"][1]["mean_spike_rate"] == "nan"
    rec = SimulationDocument.from_dict(d).runs[1]
    assert rec.window_max_norms.dtype == float and rec.window_max_norms[0] == -math.inf
    assert isinstance(rec.worst_window_max_norm, float) and rec.worst_window_max_norm == math.inf
    assert isinstance(rec.mean_spike_rate, float) and math.isnan(rec.mean_spike_rate)
    assert rec.min_interspike_measured is not None and rec.min_interspike_measured[0, 1] == math.inf
    assert SimulationDocument.from_dict(d).options["max_spike_rate"] == math.inf


def test_the_report_labels_every_case_with_case_label(cart_run):
    from spikecert.reports import ReportData, render_report
    from spikecert.reports import plots as P

    study, cert, run = cart_run
    labels = [case_label(c) for c in study.cases]
    assert labels == ["continuous", f"Delta = {PER_NEURON}", "Delta = 0.001"]
    data = ReportData.from_results(cert, run, study=study)
    assert [r.label for r in data.simulation.runs] == [f.label for f in data.simulation.figure] == labels
    styles = P.series_styles([c.threshold for c in study.cases])  # ordered by the largest neuron threshold
    assert [s.label for s in styles.values()] == [labels[0], labels[2], labels[1]]
    html = render_report(data)
    bounds = html[html.index('id="bounds"'):html.index('id="plots"')]
    assert re.findall(r'<td class="label">(?:<span class="swatch"[^>]*></span>)?([^<]*)</td>', bounds) == labels
    validation = html[html.index('id="validation"'):html.index('id="reproducibility"')]
    rows = re.findall(r"<tr(?: class=\"\w*\")?>\s*<td>([^<]*)</td><td class=\"num\">2</td>", validation)
    assert rows == labels
    header = re.search(r'<th class="num">IC</th>(.*?)</tr>', validation, flags=re.S).group(1)
    assert re.findall(r'<th class="num">([^<]*)</th>', header) == labels
    plots = html[html.index('id="plots"'):html.index('id="validation"')]
    assert "Spike raster, Delta = " in plots
    for label in labels[1:]:
        assert f">{label}<" in plots  # the panel titles and the point labels of the trade-off plot
    assert "Δ =" not in html  # no second label function (it wrote "Δ = 0.001")
