"""python-control in and out (spikecert/control_io.py, issue 14): ClosedLoop.from_control
takes StateSpace / TransferFunction / LinearICSystem blocks in continuous time, carries
their names, broadcasts thresholds; every block and the closed loop go back to
python-control, cross-checked against python-control's own interconnection."""

from __future__ import annotations

import control
import numpy as np
import pytest

import spikecert
from spikecert import ClosedLoop
from spikecert.control_io import controller_to_control, system_names
from spikecert.errors import SpecError
from spikecert.model import ActuatorLink, Decoder, Encoder, Nonlinearity, ObserverController, Plant, Signal

PLANT = control.ss([[0.0, 1.0], [2.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]], 0,
                   states=["angle", "rate"], inputs=["torque"], outputs=["angle_meas", "rate_meas"], name="pendulum")
DECODER = control.ss(-40.0 * np.eye(2), 40.0 * np.eye(2), np.eye(2), 0)
CONTROLLER = control.ss([[-20.0]], [[1.0, 0.0]], [[-10.0]], [[-30.0, -8.0]])


def loop(**kw):
    kw.setdefault("thresholds", 0.01)
    return ClosedLoop.from_control(PLANT, DECODER, CONTROLLER, **kw)


def test_names_come_from_the_systems_and_default_labels_are_not_names():
    lp = loop()
    assert lp.name == "pendulum"
    assert lp.plant.names() == dict(states=["angle", "rate"], inputs=["torque"], outputs=["angle_meas", "rate_meas"])
    unnamed = control.ss(PLANT.A, PLANT.B, PLANT.C, 0)
    assert system_names(unnamed) == dict(states=None, inputs=None, outputs=None)
    plain = ClosedLoop.from_control(unnamed, DECODER, CONTROLLER, thresholds=0.01)
    assert plain.name == "closed loop" and not plain.plant.named
    assert plain.plant.names() == dict(states=["x1", "x2"], inputs=["u1"], outputs=["y1", "y2"])


@pytest.mark.parametrize("thresholds, expected", [
    (0.01, [[0.01, 0.01], [0.01, 0.01]]),
    ([0.01, 0.02], [[0.01, 0.01], [0.02, 0.02]]),
    ([[0.01, 0.03], [0.02, 0.04]], [[0.01, 0.03], [0.02, 0.04]]),
])
def test_thresholds_broadcast_to_every_neuron_of_the_link(thresholds, expected):
    enc = loop(thresholds=thresholds).encoder
    np.testing.assert_array_equal(enc.thresholds, expected)
    np.testing.assert_array_equal(enc.amplitudes, expected)


def test_transfer_functions_and_interconnections_are_accepted():
    s = control.tf("s")
    plant_tf = 1 / (s * s + s - 2)
    lp = ClosedLoop.from_control(plant_tf, control.tf([40.0], [1.0, 40.0]), control.tf([-30.0, -610.0], [1.0, 20.0]),
                                 thresholds=0.01)
    assert lp.plant.n_p == 2 and lp.plant.state_names is None  # a realization's states are not the user's
    # the realization reproduces the transfer function
    got = lp.plant.to_control()
    np.testing.assert_allclose(np.asarray(got(0.3 + 1.1j)).ravel(), np.asarray(plant_tf(0.3 + 1.1j)).ravel(),
                               rtol=1e-10)
    # a LinearICSystem (python-control's interconnection of linear systems) as the plant
    motor = control.ss([[-5.0]], [[5.0]], [[1.0]], 0, inputs="v", outputs="tau", states="i", name="motor")
    arm = control.ss(PLANT.A, PLANT.B, PLANT.C, 0, inputs="tau", outputs=["angle_meas", "rate_meas"],
                     states=["angle", "rate"], name="arm")
    ic = control.interconnect([motor, arm], inputs="v", outputs=["angle_meas", "rate_meas"], name="motor_arm")
    assert isinstance(ic, control.LinearICSystem)
    lp = ClosedLoop.from_control(ic, DECODER, CONTROLLER, thresholds=0.01)
    assert lp.plant.n_p == 3 and lp.name == "motor_arm"
    assert lp.plant.output_names == ("angle_meas", "rate_meas") and lp.plant.input_names == ("v",)


@pytest.mark.parametrize("change, message", [
    (dict(plant=control.ss(PLANT.A, PLANT.B, PLANT.C, 0, dt=0.01)), "plant: is a discrete-time system (dt = 0.01)"),
    (dict(plant=np.eye(2)), "plant: is of type numpy.ndarray; expected a control.StateSpace"),
    (dict(plant=control.ss(PLANT.A, PLANT.B, PLANT.C, [[1.0], [0.0]])), "plant: has a nonzero feedthrough D"),
    (dict(decoder=control.ss(-np.eye(2), np.eye(2), np.eye(2), np.eye(2))), "decoder: has a nonzero feedthrough D"),
    (dict(decoder=None), "decoder: is None but the sensor link spikes"),
    (dict(thresholds=None), "links: has no spiking link"),
    (dict(thresholds=-0.01), "encoder.thresholds: has a threshold <= 0"),
    (dict(thresholds=[0.01, 0.02, 0.03]), "encoder.thresholds: has shape (1, 3)"),
    (dict(controller=control.ss([[-1.0]], [[1.0]], [[1.0]], [[1.0]])), "controller.D: is 1x1; expected n_u x n_yhat"),
    (dict(noise=["__import__('os').system('true')", "0"]), "noise.signals[0]:"),
    (dict(actuator_thresholds=0.1), "actuator_thresholds: is given without an actuator filter"),
])
def test_bad_blocks_are_spec_errors_naming_the_block(change, message):
    kw = dict(plant=PLANT, decoder=DECODER, controller=CONTROLLER, thresholds=0.01) | change
    with pytest.raises(SpecError) as info:
        ClosedLoop.from_control(kw.pop("plant"), kw.pop("decoder"), kw.pop("controller"), **kw)
    assert str(info.value).startswith(message), str(info.value)


def test_noise_is_written_as_in_a_spec_file():
    lp = loop(noise=["0.01*sin(100*t)", None])
    assert lp.noise.expressions[0].to_source() == "0.01*sin(100*t)" and lp.noise.expressions[1] is None
    assert lp.noise.bounds == (None, 0.0)
    assert loop().noise == Signal.zero(2)


def test_static_and_spikecert_controllers():
    static = ClosedLoop.from_control(PLANT, DECODER, [[-30.0, -8.0]], thresholds=0.01)
    assert static.controller.A.shape == (0, 0)
    np.testing.assert_array_equal(static.controller.D, [[-30.0, -8.0]])
    obs = ObserverController(K=np.zeros((1, 4)), L=np.zeros((4, 2)))
    assert ClosedLoop.from_control(PLANT, DECODER, obs, thresholds=0.01).controller is obs


def test_the_continuous_baseline_is_python_controls_own_interconnection():
    """The closed loop spikecert certifies (every link continuous) has the poles and the
    frequency response from the noise w to x_p of python-control's interconnection of the
    same three systems (positive feedback: u = K(s) F(s) (y + w))."""
    lp = loop()
    base = lp.continuous_baseline()
    sys = base.to_control()
    assert base.inputs == ("w[angle_meas]", "w[rate_meas]") and base.outputs == ("angle", "rate")
    L = CONTROLLER * DECODER  # y (+ w) -> u
    closed = control.feedback(L, PLANT, sign=+1)  # w -> u with u = L (w + P u)
    plant_x = control.ss(PLANT.A, PLANT.B, np.eye(2), 0)
    ic = plant_x * closed  # w -> x_p (its own copy of the plant adds the open-loop poles: compare closed's)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(sys.A)), np.sort_complex(np.linalg.eigvals(closed.A)),
                               rtol=1e-9, atol=1e-9)
    for s in (0.2j, 1.0 + 3.0j, 10.0j):
        np.testing.assert_allclose(np.asarray(sys(s, squeeze=False)).reshape(2, 2),
                                   np.asarray(ic(s, squeeze=False)).reshape(2, 2), rtol=1e-9, atol=1e-12)


def test_the_error_system_takes_the_spike_errors_as_inputs():
    lp = loop()
    blocks = lp.lower().linear_blocks()
    err = lp.error_system()
    assert err.inputs[:2] == ("e[angle_meas]", "e[rate_meas]") and err.spike_error
    np.testing.assert_array_equal(err.B[:, :2], -blocks["B_e"])
    np.testing.assert_array_equal(err.A, blocks["A"])
    np.testing.assert_array_equal(err.B[:, 2:], lp.continuous_baseline().B)
    assert err.to_control().nstates == 2 + 2 + 1
    # with the actuator link spiking too, its channels are named by the plant's inputs
    both = loop(actuator=control.ss([[-20.0]], [[20.0]], [[1.0]], 0), actuator_thresholds=0.1)
    assert isinstance(both.actuator, ActuatorLink) and both.actuator.spiking
    assert both.error_system().inputs[:3] == ("e[angle_meas]", "e[rate_meas]", "e[torque]")
    assert both.error_system().states[2:3] == ("x_g1",)


def test_blocks_go_back_to_python_control():
    lp = loop()
    p = lp.plant.to_control()
    np.testing.assert_array_equal(p.A, PLANT.A)
    assert p.state_labels == ["angle", "rate"] and p.output_labels == ["angle_meas", "rate_meas"]
    np.testing.assert_array_equal(lp.decoder.to_control().A, DECODER.A)
    np.testing.assert_array_equal(lp.controller.to_control().D, CONTROLLER.D)
    ctrl = controller_to_control(lp)
    np.testing.assert_array_equal(ctrl.A, CONTROLLER.A)
    np.testing.assert_array_equal(ctrl.D, CONTROLLER.D)
    assert ctrl.output_labels == ["torque"]
    bent = Plant(A=PLANT.A, B=PLANT.B, C=PLANT.C, nonlinearity=_sine())
    with pytest.raises(SpecError, match="plant.nonlinearity: has a nonlinearity psi"):
        bent.to_control()
    nonlinear = ClosedLoop.from_control(bent, DECODER, CONTROLLER, thresholds=0.01)
    with pytest.raises(SpecError, match="has a plant nonlinearity psi"):
        nonlinear.continuous_baseline().to_control()


def _sine() -> Nonlinearity:
    from spikecert.expr import parse_expr

    return Nonlinearity(offset=np.zeros(2), G=[[0.0], [1.0]], H=[[1.0, 0.0]], phi=(parse_expr("sin(z)", names=["z"]),),
                        lipschitz=[1.0])


def test_names_reach_the_certificate():
    cert = spikecert.certify(loop())
    assert cert.info["names"] == dict(states=["angle", "rate"], inputs=["torque"], outputs=["angle_meas", "rate_meas"])
    plain = spikecert.certify(ClosedLoop.from_control(control.ss(PLANT.A, PLANT.B, PLANT.C, 0), DECODER, CONTROLLER,
                                                      thresholds=0.01))
    assert "names" not in plain.info
    # two different loops have different fingerprints, one loop always the same
    assert cert.spec_sha256 == spikecert.certify(loop()).spec_sha256 != plain.spec_sha256


def test_a_decoder_or_actuator_given_as_spikecert_objects_passes_through():
    dec = Decoder(A=DECODER.A, B=DECODER.B, C=DECODER.C)
    np.testing.assert_array_equal(loop().decoder.A, dec.A)
    assert ClosedLoop.from_control(PLANT, dec, CONTROLLER, thresholds=0.01).decoder is dec
    link = ActuatorLink(encoder=Encoder(thresholds=0.1), decoder=Decoder(A=[[-20.0]], B=[[20.0]], C=[[1.0]]))
    lp = loop(actuator=link)
    assert lp.actuator.encoder.thresholds.shape == (1, 2)
    with pytest.raises(SpecError, match="actuator_thresholds: is given with an ActuatorLink"):
        loop(actuator=link, actuator_thresholds=0.1)
