"""One rule decides the metric window of a run over another horizon (issue 25, STYLE "one
rule per concept"): spikecert.model.metric_window, called by simulate, sweep, falsify and
check --validate.  The spec of these tests measures [3, 4] of a 4 s run: over 2 s every
command measures [1.5, 2] (before: sweep [1.8, 2], falsify [1, 2], validate [0, 2])."""

from __future__ import annotations

from pathlib import Path

import pytest

import spikecert.falsify.core as falsify_core
import spikecert.simulate.study as simulate_study
from spikecert.certify import certify
from spikecert.model import SimulationSettings, metric_window, window_for
from spikecert.spec import load_spec

SMALL = Path(__file__).resolve().parents[1] / "sweep" / "data" / "small_loop.toml"


class _Measured(Exception):
    """Raised by a stand-in once it has seen the window it was asked to measure."""


def test_the_window_moves_with_the_run_when_it_ends_it():
    sim = load_spec(SMALL).simulation
    assert (sim.horizon, sim.window) == (4.0, (3.0, 4.0))
    assert metric_window(sim, 2.0) == window_for(sim.window, sim.horizon, 2.0) == (1.5, 2.0)
    assert metric_window(sim, 40.0) == (30.0, 40.0)  # [9, 10] of 10 s is [90, 100] of 100 s
    assert metric_window(sim, 4.0) == (3.0, 4.0)
    inside = SimulationSettings(horizon=10.0, window=(5.0, 6.0), initial_conditions=sim.initial_conditions,
                                x_f0=sim.x_f0, x_c0=sim.x_c0)
    assert metric_window(inside, 8.0) == (5.0, 6.0) and metric_window(inside, 5.5) == pytest.approx((4.95, 5.5))
    assert metric_window(None, 2.0) == pytest.approx((1.8, 2.0))  # no [simulation] table: the last tenth


@pytest.fixture(scope="module")
def small():
    study = load_spec(SMALL)
    return study, certify(study)


def _recording_run_case(seen: list, monkeypatch) -> None:
    def run_case(case, bound, ics, x_f0, x_c0, horizon, window, **_kw):
        seen.append((float(horizon), tuple(float(w) for w in window)))
        raise _Measured

    monkeypatch.setattr(simulate_study, "run_case", run_case)


def test_simulate_sweep_falsify_and_validate_measure_the_same_window(small, monkeypatch):
    from spikecert.ci.validation import validate
    from spikecert.sweep.run import sweep

    study, cert = small
    seen: list = []
    _recording_run_case(seen, monkeypatch)
    with pytest.raises(_Measured):
        simulate_study.run_study(study, cert, horizon=2.0)
    with pytest.raises(_Measured):
        validate(study, cert, horizon=2.0, n_initial=1)
    with pytest.raises(_Measured):
        sweep(SMALL, {"delta": [0.05]}, simulate=True, horizon=2.0, max_ics=1, jobs=1)

    class Evaluator:
        def __init__(self, case, bound, space, *, horizon, window, **_kw):
            seen.append((float(horizon), tuple(float(w) for w in window)))
            raise _Measured

    monkeypatch.setattr(falsify_core, "Evaluator", Evaluator)
    with pytest.raises(_Measured):
        falsify_core.falsify(study, cert, budget=1, horizon=2.0, t_after=0.5)
    assert seen == [(2.0, (1.5, 2.0))] * 4
