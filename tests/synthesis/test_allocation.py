"""The threshold allocation (issue 11): the E-box model is certify's E-box route, its
convex optimum is the true optimum (a brute-force grid of certify's own bounds agrees
within 1 %), and an out-of-reach target is refused with its floor."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spikecert.certify import certify
from spikecert.spec import load_spec
from spikecert.spec.loader import read_spec_data
from spikecert.synthesis.allocation import InfeasibleTarget, allocate, rate_model
from spikecert.synthesis.evaluate import Evaluator
from spikecert.synthesis.problem import DesignProblem, StructureFreedom, Target, ThresholdFreedom, read_problem

ROOT = Path(__file__).resolve().parents[2]
SMALL = Path(__file__).parent / "specs" / "first_order_design.toml"
CART = ROOT / "examples" / "cart_pendulum.toml"

#: The brute-force grid: GRID x GRID thresholds per neuron, log-spaced, then the same
#: again on a window of ZOOM grid steps around the best cell.
GRID = 41
ZOOM = 2
AGREEMENT = 0.01  # the "within 1 %"


def _problem(share: str = "neuron", ult: float = 0.05, n_y: int = 1) -> DesignProblem:
    return DesignProblem(target=Target(ultimate_bound=ult), objective="certified_rate", weights=np.ones(n_y),
                         thresholds=ThresholdFreedom(share=share, lo=1e-5, hi=1.0), structure=StructureFreedom(),
                         budget=1, front=2)


@pytest.fixture(scope="module")
def small():
    study = load_spec(SMALL)
    return study, Evaluator(study, _problem())


def _grid_best(ev: Evaluator, lo_pos, hi_pos, lo_neg, hi_neg) -> tuple[float, np.ndarray, float, float]:
    """The smallest certified rate on the grid among points certify says meet the target."""
    best, arg = np.inf, None
    pos = np.geomspace(lo_pos, hi_pos, GRID)
    neg = np.geomspace(lo_neg, hi_neg, GRID)
    for a in pos:
        for b in neg:
            p = ev.point(np.array([[a, b]]))
            if p.meets and p.rate is not None and p.rate < best:
                best, arg = p.rate, p.thresholds
    assert arg is not None, "no grid point meets the target"
    return best, arg, pos[1] / pos[0], neg[1] / neg[0]


def test_allocation_matches_a_brute_force_grid_of_certify_bounds_within_one_percent(small):
    _study, ev = small
    designed = ev.optimise()
    assert designed.meets
    best, arg, step_p, step_n = _grid_best(ev, 1e-4, 0.2, 1e-4, 0.2)
    a, b = arg[0]
    best, arg, _, _ = _grid_best(ev, a / step_p ** ZOOM, a * step_p ** ZOOM, b / step_n ** ZOOM, b * step_n ** ZOOM)
    assert designed.rate is not None
    assert abs(designed.rate - best) <= AGREEMENT * best, (designed.rate, best, designed.thresholds, arg)
    # the grid cannot beat the convex optimum by more than its resolution
    assert best >= designed.rate * (1 - AGREEMENT)


def test_the_designed_point_sits_on_the_target_and_a_hair_more_misses_it(small):
    """The allocation uses the target up to the rounding of the written thresholds (four
    significant digits, rounded down: at most 0.1 %): certify's bound at the chosen
    thresholds meets it, and the same thresholds 0.25 % larger do not."""
    _study, ev = small
    p = ev.optimise()
    assert p.ultimate is not None and p.ultimate <= 0.05
    assert p.ultimate >= 0.05 * (1 - 1e-3)
    assert all(float(f"{v:.4g}") == v for v in p.thresholds.flat)
    assert not ev.point(p.thresholds * 1.0025).meets


def test_a_bound_just_above_the_target_is_not_met(small):
    _study, ev = small
    p = ev.optimise()
    assert p.ultimate is not None
    tight = Target(ultimate_bound=p.ultimate * (1 - 1e-12))
    assert not ev.point(p.thresholds, tight).meets
    assert ev.point(p.thresholds, Target(ultimate_bound=p.ultimate)).meets


@pytest.mark.parametrize("d", [[[1e-3, 1e-3], [1e-3, 1e-3]], [[2e-3, 1e-4], [5e-4, 3e-3]],
                               [[0.05, 0.01], [1e-4, 1e-4]]])
def test_the_model_is_certify_e_box_route_on_an_lti_loop(d):
    """No refinement applies to the cart-pole: the model's bound and rates are certify's."""
    study = load_spec(CART)
    loop = study.loops[0].with_threshold(np.array(d))
    model = rate_model(loop)
    b = certify(loop).bounds[1]
    assert model.ultimate(np.array(d)) == pytest.approx(b.ultimate_bound_xp, rel=1e-9)
    assert model.rates(np.array(d)) == pytest.approx(np.ravel(b.max_spike_rate), rel=1e-9)


def test_shared_thresholds_are_shared_and_cost_more_than_free_ones():
    study = load_spec(CART)
    model = rate_model(study.loops[0])
    target = Target(ultimate_bound=0.3)
    out = {s: allocate(model, target, ThresholdFreedom(share=s), np.ones(2)) for s in ("uniform", "channel", "neuron")}
    u = out["uniform"].thresholds
    assert np.all(u == u.flat[0])
    c = out["channel"].thresholds
    assert np.all(c[:, 0] == c[:, 1])
    assert out["neuron"].rate <= out["channel"].rate * (1 + 1e-6) <= out["uniform"].rate * (1 + 1e-6)
    for a in out.values():
        assert model.ultimate(a.thresholds) <= 0.3


def test_a_target_below_the_noise_floor_is_refused_with_the_floor():
    study = load_spec(CART)
    model = rate_model(study.loops[0])
    with pytest.raises(InfeasibleTarget, match=r"noise and disturbance alone") as info:
        allocate(model, Target(ultimate_bound=1e-7), ThresholdFreedom(lo=1e-5), np.ones(2))
    assert "1e-05" in str(info.value)


def test_component_and_output_targets_bind_their_rows(small):
    study = load_spec(CART)
    data, _ = read_spec_data(CART)
    problem = read_problem({**data, "design": {"target": {"outputs": [0.05, float("inf")]}}}, study)
    model = rate_model(study.loops[0])
    a = allocate(model, problem.target, problem.thresholds, problem.weights)
    y = model.C_abs @ model.x_lim(a.thresholds)
    assert y[0] <= 0.05 * (1 + 1e-9)
    assert y[0] >= 0.05 * (1 - 1e-4)  # the binding row


@pytest.mark.slow
def test_certify_is_never_above_the_model_on_the_nonlinear_reference_example():
    """With sector terms and the limsup refinements, certify's bound and rates are at most
    the model's (the model's optimum is a feasible start for the exact stage)."""
    study = load_spec(ROOT / "examples" / "single_link_manipulator.toml")
    ev = Evaluator(study, _problem(ult=2.0, n_y=4))
    rng = np.random.default_rng(0)
    for _ in range(4):
        d = 10 ** rng.uniform(-3, 0, size=(4, 2))
        p = ev.point(d)
        assert p.ultimate is not None
        assert p.ultimate <= ev.model.ultimate(d) * (1 + 1e-12)
        rates = np.ravel(p.entry.max_spike_rate)
        assert np.all(rates <= ev.model.rates(d) * (1 + 1e-12) + 1e-12)
