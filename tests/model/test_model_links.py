"""The closed loop with a spiking actuator link (THEORY section 7): its parts, the
stacked neurons, the generic lowered form and the series pair."""

from __future__ import annotations

import numpy as np
import pytest

from spikecert.design import design_observer_controller
from spikecert.errors import SpecError
from spikecert.expr import parse_expr
from spikecert.linalg import augmented_pair, series_pair
from spikecert.model import ActuatorLink, ClosedLoop, Decoder, Encoder, LTIController, Nonlinearity, Plant, Signal

PLANT = Plant(A=[[0.0, 1.0], [-1.0, -1.0]], B=[[0.0], [1.0]], C=[[1.0, 0.0]])
G = Decoder(A=[[-20.0]], B=[[20.0]], C=[[1.0]])
F = Decoder(A=[[-10.0]], B=[[10.0]], C=[[1.0]])
LTI = LTIController(A=[[-2.0]], B=[[1.0]], C=[[-1.0]], D=[[-1.0]])


def loop(**kw) -> ClosedLoop:
    parts = dict(plant=PLANT, encoder=None, decoder=None, controller=LTI, noise=Signal.zero(1),
                 disturbance=Signal.zero(0), actuator=ActuatorLink(Encoder([[0.1, 0.1]]), G))
    parts.update(kw)
    return ClosedLoop(**parts)


def test_a_loop_without_a_spiking_link_is_refused():
    with pytest.raises(SpecError, match="has no spiking link"):
        loop(actuator=None)
    with pytest.raises(SpecError, match="has no spiking link"):
        loop(actuator=ActuatorLink(encoder=None, decoder=G))


@pytest.mark.parametrize(("kw", "path"), [
    (dict(actuator=ActuatorLink(Encoder([[0.1, 0.1], [0.1, 0.1]]), G)), "links.actuator.encoder"),
    (dict(actuator=ActuatorLink(Encoder([[0.1, 0.1]]), Decoder(A=[[-1.0]], B=[[1.0, 1.0]], C=[[1.0]]))),
     "links.actuator.decoder.B"),
    (dict(encoder=Encoder([[0.1, 0.1]])), "decoder"),
])
def test_a_link_of_the_wrong_size_is_refused_with_its_place(kw, path):
    with pytest.raises(SpecError) as info:
        loop(**kw)
    assert info.value.path == path


def test_a_spiking_link_needs_its_decoder():
    with pytest.raises(SpecError, match="is spiking but has no decoder"):
        ActuatorLink(Encoder([[0.1, 0.1]]), None)


def test_neurons_stack_sensor_first_and_thresholds_split_back():
    both = loop(encoder=Encoder([[0.01, 0.02]]), decoder=F)
    assert both.link_sizes == (("sensor", 1), ("actuator", 1))
    assert both.spike_encoder.thresholds.tolist() == [[0.01, 0.02], [0.1, 0.1]]
    other = both.with_threshold([[1.0, 1.0], [2.0, 3.0]])
    assert other.encoder is not None and other.encoder.thresholds.tolist() == [[1.0, 1.0]]
    assert other.actuator is not None and other.actuator.encoder is not None
    assert other.actuator.encoder.thresholds.tolist() == [[2.0, 3.0]]
    assert both.with_threshold(0.5).spike_encoder.thresholds.tolist() == [[0.5, 0.5]] * 2


def test_the_lowered_loop_is_the_loop_written_out():
    """X = (x_p, x_g, x_c) for the actuator-only loop: x_p' = A_p x_p + B_p x_g,
    x_g' = A_g x_g + B_g u_c (baseline), u_c = C_c x_c + D_c y, x_c' = A_c x_c + B_c y."""
    low = loop().lower()
    assert low.dims == dict(n_p=2, n_f=0, n_c=1, n_y=1, n_u=1, n_d=0, n_yhat=1, n_g=1)
    A = low.linear_blocks()["A"]
    want = np.array([[0.0, 1.0, 0.0, 0.0],
                     [-1.0, -1.0, 1.0, 0.0],
                     [20.0 * -1.0, 0.0, -20.0, 20.0 * -1.0],
                     [1.0, 0.0, 0.0, -2.0]])
    np.testing.assert_array_equal(A, want)
    (lk,) = low.spiking
    assert lk.name == "actuator" and lk.rows.tolist() == [[-1.0, 0.0, 0.0, -1.0]]
    assert low.spike_entry().ravel().tolist() == [0.0, 0.0, 20.0, 0.0]
    assert not low.seed_structure and low.link("actuator").spiking and not low.link("sensor").spiking


def test_the_series_pair_is_section_7s():
    A, B, C = series_pair(PLANT.A, PLANT.B, PLANT.C, G.A, G.B, G.C, np.zeros((0, 0)), np.zeros((0, 1)),
                          np.zeros((1, 0)))
    np.testing.assert_array_equal(A, [[0, 1, 0], [-1, -1, 1], [0, 0, -20]])
    np.testing.assert_array_equal(B, [[0], [0], [20]])
    np.testing.assert_array_equal(C, [[1, 0, 0]])
    # without an actuator filter it is the augmented pair of section 3
    A2, B2, C2 = series_pair(PLANT.A, PLANT.B, PLANT.C, np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)),
                             F.A, F.B, F.C)
    for got, want in zip((A2, B2, C2), augmented_pair(PLANT.A, PLANT.B, PLANT.C, F.A, F.B, F.C)):
        np.testing.assert_array_equal(got, want)


def test_observer_design_on_plant_and_both_filters():
    ctrl = design_observer_controller(PLANT, F, [-1, -2, -3, -4], [-5, -6, -7, -8], actuator=G)
    assert ctrl.K.shape == (1, 4) and ctrl.L.shape == (4, 1)
    low = loop(encoder=Encoder([[0.01, 0.01]]), decoder=F, controller=ctrl).lower()
    eig = np.sort(np.linalg.eigvals(low.linear_blocks()["A"]).real)
    np.testing.assert_allclose(eig, np.arange(-8, 0), atol=1e-6)  # separation principle


def test_the_target_is_an_equilibrium_through_the_actuator_filter():
    """u0 is the plant input at the target: with an actuator filter of DC gain 2 the
    observer's offset is u0 / 2 less its feedback of x_g there, so the plant receives
    exactly u0, which balances its constant psi(0) = -0.7; every residual is zero."""
    inert = Nonlinearity(offset=[-0.7], G=[[0.0]], H=[[0.0]], phi=(parse_expr("sin(z)"),), lipschitz=[1.0])
    plant = Plant(A=[[-1.0]], B=[[1.0]], C=[[1.0]], y0=[0.5], nonlinearity=inert)
    g = Decoder(A=[[-10.0]], B=[[20.0]], C=[[1.0]])
    ctrl = design_observer_controller(plant, None, [-2, -3], [-4, -5], actuator=g, u0=[0.7])
    low = ClosedLoop(plant=plant, encoder=None, decoder=None, controller=ctrl, noise=Signal.zero(1),
                     disturbance=Signal.zero(0), actuator=ActuatorLink(Encoder([[0.1, 0.1]]), g)).lower()
    np.testing.assert_allclose(low.u_eq, [0.7], rtol=1e-12)
    np.testing.assert_allclose(low.link("actuator").x_eq, [0.7], rtol=1e-12)
    np.testing.assert_allclose(low.uc_eq, [0.35], rtol=1e-12)
    for name, r in low.residuals.items():
        assert not r.size or np.max(np.abs(r)) < 1e-12, name


def _same_numbers(mine, theirs, renamed: dict[str, str]) -> None:
    """Two certificates with the same verdict, checks (ids up to the links' names), statuses,
    margins and bounds."""
    def rename(text: str) -> str:
        for new, old in renamed.items():
            text = text.replace(f"{new}.", f"{old}.")
        return text

    assert mine.verdict == theirs.verdict == "certified"
    assert [(rename(c.id), c.status, c.margin) for c in mine.checks] == \
        [(c.id, c.status, c.margin) for c in theirs.checks]
    assert len(mine.bounds) == len(theirs.bounds) > 1
    for a, b in zip(mine.bounds, theirs.bounds):
        assert (a.ultimate_bound_xp, a.envelope, a.min_interspike_time, a.max_spike_rate, a.dwell_time_from_t0) == \
            (b.ultimate_bound_xp, b.envelope, b.min_interspike_time, b.max_spike_rate, b.dwell_time_from_t0)
        assert a.ultimate_bound_xp is not None and a.min_interspike_time is not None or a.continuous


def test_a_role_declared_under_another_name_takes_the_sensors_place_and_certifies_as_it():
    """A new link role is a declaration (issue 25): a role named "feedback" with the
    sensor's signals (y -> yhat) and words sits in the sensor's place, and its loop
    certifies with the sensor loop's numbers, check ids included (the words say "" for
    their prefix)."""
    from dataclasses import replace
    from pathlib import Path

    from spikecert.certify import certify
    from spikecert.model import SENSOR, Link, Role
    from spikecert.spec import load_spec

    feedback = Role("feedback", source="y", destination="yhat", symbol="f", error="y_hat_e", residual="decoder",
                    listed_empty=True, words=SENSOR.words)
    assert feedback != SENSOR
    small = load_spec(Path(__file__).resolve().parents[1] / "sweep" / "data" / "small_loop.toml").loops[0]
    sensor = small.link("sensor")
    moved = replace(small, links=(Link("feedback", encoder=sensor.encoder, decoder=sensor.decoder, role=feedback),))
    assert [lk.name for lk in moved.links] == ["feedback", "actuator"] and moved.encoder is sensor.encoder
    assert moved.lower().link_into("yhat").name == "feedback"
    kw = dict(initial_conditions=[[0.3, 0.0]])
    _same_numbers(certify(moved, **kw), certify(small, **kw), {})


def test_a_role_declared_under_another_name_takes_the_plant_inputs_place_and_certifies_as_it():
    """The same in the other place (u_c -> u): a role named "drive" with the signals of the
    link into the plant; its checks are named after it (drive.decoder_hurwitz, ...), their
    numbers are the actuator link's."""
    from spikecert.certify import certify
    from spikecert.model import Link, Role

    drive = Role("drive", source="uc", destination="u", symbol="g", error="u_hat_e", superscript="^u",
                 residual="actuator")
    theirs = loop()
    spiking = theirs.link("actuator")
    mine = ClosedLoop(plant=PLANT, controller=LTI, noise=Signal.zero(1), disturbance=Signal.zero(0),
                      links=(Link("drive", encoder=spiking.encoder, decoder=spiking.decoder, role=drive),))
    assert [lk.name for lk in mine.links] == ["sensor", "drive"] and mine.actuator == theirs.actuator
    kw = dict(deltas=[0.1], initial_conditions=[[0.1, 0.0]])
    mine_cert = certify(mine, **kw)
    assert "drive.decoder_hurwitz" in [c.id for c in mine_cert.checks]
    _same_numbers(mine_cert, certify(theirs, **kw), {"drive": "actuator"})


def test_two_links_in_one_place_are_refused():
    from spikecert.model import SENSOR, Link, Role

    feedback = Role("feedback", source="y", destination="yhat", symbol="f", error="y_hat_e", words=SENSOR.words)
    with pytest.raises(SpecError, match=r"links: places 'sensor' and 'feedback' in one place.*one link from y to yhat"):
        loop(links=(Link("sensor", encoder=Encoder([[0.1, 0.1]]), decoder=F),
                    Link("feedback", encoder=Encoder([[0.1, 0.1]]), decoder=F, role=feedback)))
    elsewhere = Role("elsewhere", source="y", destination="u", symbol="e", error="e_hat_e")
    with pytest.raises(SpecError, match=r"links: names \['elsewhere'\].*in the place of one"):
        loop(links=(Link("elsewhere", encoder=Encoder([[0.1, 0.1]]), decoder=F, role=elsewhere),))
