"""ClosedLoop and LoweredLoop (spikecert/model/loop.py, lowering.py): the consistency checks between the parts,
``with_threshold``, and the lowered numeric form of THEORY section 1 (equilibrium, linear
blocks of Sigma_cont, sector channels, augmented pair) on small loops computed by hand."""

from __future__ import annotations

import contextlib
import math
import re
from dataclasses import replace

import control
import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.model import (
    ClosedLoop,
    Decoder,
    Encoder,
    LTIController,
    Nonlinearity,
    ObserverController,
    Plant,
    Signal,
)


@contextlib.contextmanager
def raises_spec(message: str, path: str):
    with pytest.raises(SpecError, match="^" + re.escape(message) + "$") as info:
        yield info
    assert info.value.path == path


def lti_loop(**change) -> ClosedLoop:
    """A one-state plant, one-state decoder and one-state LTI controller (hand example 1):

    x_p' = x_p + u + 0.3 d,  y = x_p + 0.5;   Delta = 0.1, alpha = 0.2 (kappa = 2);
    x_f' = -4 x_f + 4 y_s;   x_c' = -2 x_c + 3 y_hat,  u = 1.5 x_c - 0.5 y_hat + 0.25.
    """
    parts = dict(
        plant=Plant(A=[[1.0]], B=[[1.0]], C=[[1.0]], F=[[0.3]], y0=[0.5]),
        encoder=Encoder(thresholds=[[0.1, 0.1]], amplitudes=[[0.2, 0.2]]),
        decoder=Decoder(A=[[-4.0]], B=[[4.0]], C=[[1.0]]),
        controller=LTIController(A=[[-2.0]], B=[[3.0]], C=[[1.5]], D=[[-0.5]], u0=[0.25]),
        noise=Signal.zero(1), disturbance=Signal.zero(1), name="hand example 1",
    )
    parts.update(change)
    return ClosedLoop(**parts)


def observer_loop(parse, copy_nonlinearity: bool = True) -> ClosedLoop:
    """Hand example 2: x_p' = x_p + u + psi(x_p), psi = -0.75 + (sin(x_p) - sin 0), y = x_p + 0.5;
    alpha = Delta; x_f' = -4 x_f + 4 y_s; the observer controller with K = (-3, 0.5),
    L = (2, 1)', u0 = 0.5 (n_c = n_p + n_f = 2)."""
    nl = Nonlinearity(offset=np.array([-0.75]), G=[[1.0]], H=[[1.0]], phi=(parse("sin(z)"),), lipschitz=[1.0])
    return ClosedLoop(
        plant=Plant(A=[[1.0]], B=[[1.0]], C=[[1.0]], y0=[0.5], nonlinearity=nl),
        encoder=Encoder(thresholds=[[0.1, 0.1]]),
        decoder=Decoder(A=[[-4.0]], B=[[4.0]], C=[[1.0]]),
        controller=ObserverController(K=[[-3.0, 0.5]], L=[[2.0], [1.0]], u0=[0.5],
                                      copy_nonlinearity=copy_nonlinearity),
        noise=Signal.zero(1), disturbance=Signal.zero(0),
    )


# --------------------------------------------------------------------------- ClosedLoop checks


@pytest.mark.parametrize(("change", "message", "path"), [
    (dict(encoder=Encoder(thresholds=[[0.1, 0.1], [0.1, 0.1]])),
     "encoder: describes 2 channels; expected one pair of neurons per plant output (n_y = 1)", "encoder"),
    (dict(decoder=Decoder(A=[[-4.0]], B=[[4.0, 1.0]], C=[[1.0]])),
     "decoder.B: has 2 columns; expected n_y = 1 columns (one per encoded channel)", "decoder.B"),
    (dict(noise=Signal.zero(2)), "noise: has 2 channels; expected n_y = 1", "noise"),
    (dict(disturbance=Signal.zero(0)), "disturbance: has 0 channels; expected n_d = 1 (columns of plant.F)",
     "disturbance"),
    (dict(controller=LTIController(A=[], B=[], C=[], D=[[1.0], [2.0]])),
     "controller.D: is 2x1; expected n_u x n_yhat = 1x1", "controller.D"),
    (dict(controller=ObserverController(K=[[1.0]], L=[[1.0]])),
     "controller.K: is 1x1; expected n_u x (n_p + n_f) = 1x2", "controller.K"),
    (dict(controller=ObserverController(K=[[1.0, 1.0]], L=[[1.0, 0.0], [0.0, 1.0]])),
     "controller.L: has 2 columns; expected n_yhat = 1", "controller.L"),
])
def test_closed_loop_rejects_parts_that_do_not_fit_together(change, message, path):
    with raises_spec(message, path):
        lti_loop(**change)


def test_closed_loop_refuses_a_statespace_as_plant_pointing_to_from_statespace():
    with raises_spec("plant: is of type control.StateSpace; expected a spikecert.model.Plant: convert a "
                     "control.StateSpace or TransferFunction with Plant.from_statespace(sys)", "plant"):
        lti_loop(plant=control.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]]))
    with raises_spec("plant: is of type control.TransferFunction; expected a spikecert.model.Plant: convert a "
                     "control.StateSpace or TransferFunction with Plant.from_statespace(sys)", "plant"):
        lti_loop(plant=control.tf([1.0], [1.0, -1.0]))
    sys = control.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]])  # the advice works: the same loop
    assert lti_loop(plant=Plant.from_statespace(sys, F=[[0.3]], y0=[0.5])).plant.n_p == 1


@pytest.mark.parametrize(("change", "message", "path"), [
    (dict(controller={"A": [], "B": [], "C": [], "D": [[1.0]]}),
     "controller: is of type dict; expected a spikecert.model.LTIController or ObserverController "
     "(or design_observer_controller(...))", "controller"),
    (dict(encoder=[[0.1, 0.1]]), "encoder: is of type list; expected a spikecert.model.Encoder", "encoder"),
    (dict(decoder=control.ss([[-4.0]], [[4.0]], [[1.0]], [[0.0]])),
     "decoder: is of type control.StateSpace; expected a spikecert.model.Decoder: build Decoder(A=sys.A, "
     "B=sys.B, C=sys.C) from a control.StateSpace", "decoder"),
    (dict(noise="0.1*sin(t)"), "noise: is of type str; expected a spikecert.model.Signal (Signal.zero(n_y) for none)",
     "noise"),
    (dict(disturbance=np.zeros(1)),
     "disturbance: is of type numpy.ndarray; expected a spikecert.model.Signal (Signal.zero(n_d) for none)",
     "disturbance"),
    (dict(plant=Decoder(A=[[-4.0]], B=[[4.0]], C=[[1.0]])),
     "plant: is of type Decoder; expected a spikecert.model.Plant", "plant"),
    (dict(name=3), "name: is of type int; expected a string", "name"),
])
def test_closed_loop_refuses_a_part_of_another_type(change, message, path):
    with raises_spec(message, path):
        lti_loop(**change)


def test_no_noise_and_no_disturbance_are_the_defaults():
    """``noise`` / ``disturbance`` left out (or None) are zero signals of the plant's sizes."""
    base = lti_loop()
    for loop in (ClosedLoop(plant=base.plant, encoder=base.encoder, decoder=base.decoder, controller=base.controller),
                 replace(base, noise=None, disturbance=None)):
        assert loop.noise == Signal.zero(base.plant.n_y)
        assert loop.disturbance == Signal.zero(base.plant.n_d)


def test_a_scalar_threshold_is_every_neuron_of_its_link():
    """Encoder(thresholds=0.01) gets one pair of neurons per channel of the link it is put in."""
    base = lti_loop()
    enc = Encoder(thresholds=0.01)
    assert enc.broadcast and enc.thresholds.shape == (1, 2)
    loop = replace(base, encoder=enc)
    assert loop.encoder.thresholds.shape == (base.plant.n_y, 2) and not loop.encoder.broadcast
    np.testing.assert_array_equal(loop.encoder.thresholds, 0.01)
    np.testing.assert_array_equal(loop.encoder.amplitudes, 0.01)
    with raises_spec("encoder.amplitudes: has shape (2,); expected one number, like the thresholds (or n_y x 2 "
                     "arrays for both)", "encoder.amplitudes"):
        Encoder(thresholds=0.01, amplitudes=[0.01, 0.02])


# --------------------------------------------------------------------------- with_threshold


def test_with_threshold_keeps_ratios_and_potential_fractions():
    loop = lti_loop(encoder=Encoder(thresholds=[[0.1, 0.2]], amplitudes=[[0.2, 0.6]],
                                    initial_potential=[[0.05, 0.05]]))
    moved = loop.with_threshold(0.01)
    enc = moved.encoder
    np.testing.assert_allclose(enc.thresholds, [[0.01, 0.01]], rtol=1e-15)
    np.testing.assert_allclose(enc.amplitudes, [[0.02, 0.03]], rtol=1e-15)  # ratios 2 and 3 kept
    np.testing.assert_allclose(enc.initial_potential, [[0.005, 0.0025]], rtol=1e-15)  # 1/2 and 1/4 of Delta
    for part in ("plant", "decoder", "controller", "noise", "disturbance", "name"):
        assert getattr(moved, part) is getattr(loop, part)
    np.testing.assert_array_equal(loop.encoder.thresholds, [[0.1, 0.2]])  # the original is unchanged


@pytest.mark.parametrize("delta", [0.0, -1.0, math.nan])
def test_with_threshold_refuses_a_non_positive_threshold(delta):
    with pytest.raises(SpecError, match=r"^encoder\.thresholds: .*expected positive thresholds$"):
        lti_loop().with_threshold(delta)


# --------------------------------------------------------------------------- lower(): LTI controller


def test_lower_lti_equilibrium_by_hand():
    """x_f_eq = -A_f^-1 B_f y0 = -(1/-4) (4 * 2 * 0.5) = 1; y_hat_eq = 1;
    x_c_eq = -A_c^-1 B_c y_hat_eq = 3/2; u_eq = 1.5 * 1.5 - 0.5 * 1 + 0.25 = 2;
    plant residual B_p u_eq + psi0 = 2 (this loop has no offset cancelling u_eq)."""
    low = lti_loop().lower()
    np.testing.assert_allclose(low.link("sensor").kappa, [2.0], rtol=1e-15)
    np.testing.assert_allclose(low.link("sensor").filter[1], [[8.0]], rtol=1e-15)  # B_f diag(kappa)
    np.testing.assert_allclose(low.link("sensor").x_eq, [1.0], rtol=1e-14)
    np.testing.assert_allclose(low.x_c_eq, [1.5], rtol=1e-14)
    np.testing.assert_allclose(low.u_eq, [2.0], rtol=1e-14)
    np.testing.assert_allclose(low.residuals["plant"], [2.0], rtol=1e-14)
    np.testing.assert_allclose(low.residuals["decoder"], [0.0], atol=1e-14)
    np.testing.assert_allclose(low.residuals["controller"], [0.0], atol=1e-14)
    np.testing.assert_array_equal(low.c0, [0.0])
    assert low.G_c is None and low.H_c is None and low.nonlinearity is None
    assert low.dims == dict(n_p=1, n_f=1, n_c=1, n_y=1, n_u=1, n_d=1, n_yhat=1)


def test_lower_target_equilibrium_with_u0_cancelling_the_plant_residual():
    """u0 = 0.25 - 2 makes u_eq = 0: the target x_p = 0 is then an equilibrium."""
    low = lti_loop(controller=LTIController(A=[[-2.0]], B=[[3.0]], C=[[1.5]], D=[[-0.5]], u0=[-1.75])).lower()
    np.testing.assert_allclose(low.u_eq, [0.0], atol=1e-14)
    for part in ("plant", "decoder", "controller"):
        np.testing.assert_allclose(low.residuals[part], 0.0, atol=1e-14)


def test_lower_static_controller():
    """n_c = 0: x_c_eq is empty and u_eq = D_c y_hat_eq + u0 = -0.5 * 1 + 0.25."""
    low = lti_loop(controller=LTIController(A=[], B=[], C=[], D=[[-0.5]], u0=[0.25])).lower()
    assert low.x_c_eq.shape == (0,) and low.A_c.shape == (0, 0)
    np.testing.assert_allclose(low.u_eq, [-0.25], rtol=1e-15)
    assert low.dims["n_c"] == 0


def test_lower_two_channel_decoder_equilibrium_by_hand():
    """A_f = [[-1, 0.5], [0, -2]], B_f = I, y0 = (1, 2): A_f x = -y0 gives x_2 = 1, x_1 = 1.5."""
    loop = ClosedLoop(
        plant=Plant(A=[[-1.0, 0.0], [0.0, -1.0]], B=[[1.0], [0.0]], C=np.eye(2), y0=[1.0, 2.0]),
        encoder=Encoder(thresholds=[[0.1, 0.1], [0.2, 0.2]]),
        decoder=Decoder(A=[[-1.0, 0.5], [0.0, -2.0]], B=np.eye(2), C=np.eye(2)),
        controller=LTIController(A=[], B=[], C=[], D=[[0.0, 0.0]]),
        noise=Signal.zero(2), disturbance=Signal.zero(0),
    )
    low = loop.lower()
    np.testing.assert_allclose(low.link("sensor").x_eq, [1.5, 1.0], rtol=1e-14)
    np.testing.assert_allclose(low.residuals["decoder"], [0.0, 0.0], atol=1e-14)


def test_lower_reports_a_decoder_without_rest_point_as_a_residual():
    """A singular A_f (an integrator) with y0 != 0 has no steady state: lower() does not raise,
    the decoder residual B_f y0 = 4 * 2 * 0.5 = 4 says so (certify's equilibrium check reads it)."""
    low = lti_loop(decoder=Decoder(A=[[0.0]], B=[[4.0]], C=[[1.0]])).lower()
    np.testing.assert_allclose(low.link("sensor").x_eq, [0.0], atol=1e-15)
    np.testing.assert_allclose(low.residuals["decoder"], [4.0], rtol=1e-15)


def test_lower_absorbs_the_gain_per_channel():
    loop = ClosedLoop(
        plant=Plant(A=-np.eye(2), B=[[1.0], [1.0]], C=np.eye(2)),
        encoder=Encoder(thresholds=[[0.1, 0.1], [0.2, 0.2]], amplitudes=[[0.3, 0.3], [0.1, 0.1]]),
        decoder=Decoder(A=-np.eye(2), B=[[1.0, 2.0], [3.0, 4.0]], C=np.eye(2)),
        controller=LTIController(A=[], B=[], C=[], D=[[0.0, 0.0]]),
        noise=Signal.zero(2), disturbance=Signal.zero(0),
    )
    low = loop.lower()
    np.testing.assert_allclose(low.link("sensor").kappa, [3.0, 0.5], rtol=1e-14)
    B_f = low.link("sensor").filter[1]  # column j times kappa_j
    np.testing.assert_allclose(B_f, [[3.0, 1.0], [9.0, 2.0]], rtol=1e-14)
    np.testing.assert_array_equal(loop.decoder.B, [[1.0, 2.0], [3.0, 4.0]])  # the model keeps the given B_f


# --------------------------------------------------------------------------- lower(): observer controller


def test_lower_observer_by_hand(parse):
    """A_cont = [[1, 0], [4, -4]], B_cont = (1, 0)', C_cont = (0, 1);
    A_c = A_cont + B_cont K - L C_cont = [[-2, -1.5], [4, -5]];
    c0 = B_cont u0 + (psi0, B_f y0) = (0.5 - 0.75, 2) = (-0.25, 2);
    x_f_eq = 0.5, x_c_eq = (0, x_f_eq), u_eq = K x_c_eq + u0 = 0.25 + 0.5 = 0.75,
    which cancels psi0 = -0.75: every residual is zero."""
    low = observer_loop(parse).lower()
    np.testing.assert_allclose(low.A_c, [[-2.0, -1.5], [4.0, -5.0]], rtol=1e-15)
    np.testing.assert_allclose(low.B_c, [[2.0], [1.0]], rtol=1e-15)
    np.testing.assert_allclose(low.C_c, [[-3.0, 0.5]], rtol=1e-15)
    np.testing.assert_array_equal(low.D_c, [[0.0]])
    np.testing.assert_allclose(low.c0, [-0.25, 2.0], rtol=1e-15)
    np.testing.assert_allclose(low.link("sensor").x_eq, [0.5], rtol=1e-15)
    np.testing.assert_allclose(low.x_c_eq, [0.0, 0.5], rtol=1e-15)
    np.testing.assert_allclose(low.u_eq, [0.75], rtol=1e-15)
    for part in ("plant", "decoder", "controller"):
        np.testing.assert_allclose(low.residuals[part], 0.0, atol=1e-15)
    np.testing.assert_array_equal(low.G_c, [[1.0], [0.0]])  # the copy of psi acts on the plant part of x_c
    np.testing.assert_array_equal(low.H_c, [[1.0, 0.0]])


def test_lower_observer_without_a_copy_of_the_nonlinearity(parse):
    low = observer_loop(parse, copy_nonlinearity=False).lower()
    assert low.G_c is None and low.H_c is None
    np.testing.assert_allclose(low.c0, [-0.25, 2.0], rtol=1e-15)  # psi(0) still enters c0


def test_observer_controller_residual_is_the_plant_residual(parse):
    """With x_c_eq = (0, x_f_eq) the observer's derivative reduces to (B_p u_eq + psi0, 0):
    a u0 that misses by 0.1 shows up in the plant and in the controller residual alike."""
    loop = observer_loop(parse)
    ctrl = loop.controller
    loop = ClosedLoop(plant=loop.plant, encoder=loop.encoder, decoder=loop.decoder,
                      controller=ObserverController(K=ctrl.K, L=ctrl.L, u0=[0.6]), noise=loop.noise,
                      disturbance=loop.disturbance)
    low = loop.lower()
    np.testing.assert_allclose(low.residuals["plant"], [0.1], rtol=1e-13)
    np.testing.assert_allclose(low.residuals["controller"], [0.1, 0.0], rtol=1e-13, atol=1e-15)


# --------------------------------------------------------------------------- linear blocks


def test_linear_blocks_by_hand():
    """THEORY section 2 / LoweredLoop.linear_blocks for hand example 1 (B_f = 8 after kappa):
    A = [[A_p, B_p D_c C_f, B_p C_c], [B_f C_p, A_f, 0], [0, B_c C_f, A_c]]."""
    blocks = lti_loop().lower().linear_blocks()
    np.testing.assert_allclose(blocks["A"], [[1.0, -0.5, 1.5], [8.0, -4.0, 0.0], [0.0, 3.0, -2.0]], rtol=1e-15)
    np.testing.assert_allclose(blocks["B_d"], [[0.3], [0.0], [0.0]], rtol=1e-15)
    np.testing.assert_allclose(blocks["B_w"], [[0.0], [8.0], [0.0]], rtol=1e-15)
    np.testing.assert_allclose(blocks["B_v"], [[-0.5], [0.0], [3.0]], rtol=1e-15)
    np.testing.assert_array_equal(blocks["C_xp"], [[1.0, 0.0, 0.0]])


def test_linear_blocks_match_a_python_control_interconnection():
    """The closed-loop matrix has the spectrum of the positive-feedback interconnection
    plant -> decoder (continuous baseline, gain kappa absorbed) -> controller -> plant."""
    loop = lti_loop()
    low = loop.lower()
    plant = control.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]])
    decoder = control.ss([[-4.0]], low.link("sensor").filter[1], [[1.0]], [[0.0]])
    ctrl = control.ss([[-2.0]], [[3.0]], [[1.5]], [[-0.5]])
    closed = control.feedback(plant, ctrl * decoder, sign=+1)
    want = np.sort_complex(np.linalg.eigvals(closed.A))
    got = np.sort_complex(np.linalg.eigvals(low.linear_blocks()["A"]))
    np.testing.assert_allclose(got, want, rtol=1e-10)
    # and the noise enters like y: the transfer w -> x_p is the one from a plant output disturbance
    G_w = control.ss(low.linear_blocks()["A"], low.linear_blocks()["B_w"], low.linear_blocks()["C_xp"], 0)
    G_ref = control.feedback(1, ctrl * decoder * plant, sign=+1) * plant * ctrl * decoder
    for s in (0.3j, 1.0 + 2.0j, 5.0):
        np.testing.assert_allclose(G_w(s), G_ref(s), rtol=1e-10)


def test_linear_blocks_of_the_observer_loop_sizes(parse):
    blocks = observer_loop(parse).lower().linear_blocks()
    assert blocks["A"].shape == (4, 4) and blocks["B_v"].shape == (4, 1) and blocks["B_d"].shape == (4, 0)
    np.testing.assert_allclose(blocks["B_v"][:, 0], [0.0, 0.0, 2.0, 1.0], rtol=1e-15)  # (B_p D_c, 0, B_c)


# --------------------------------------------------------------------------- nonlinear channels


def test_nonlinear_channels_with_a_copy_in_the_controller(parse):
    """Full state (x_p, x_f, x_c1, x_c2): the sector term G phi(H x_p) enters the plant and the
    controller's copy, the increment phi(H_c x_c) - phi(H x_p) the controller only (THEORY 4)."""
    channels = observer_loop(parse).lower().nonlinear_channels()
    assert [c["kind"] for c in channels] == ["sector", "incremental"]
    sector, inc = channels
    np.testing.assert_array_equal(sector["G"], [1.0, 0.0, 1.0, 0.0])
    np.testing.assert_array_equal(sector["H"], [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(inc["G"], [0.0, 0.0, 1.0, 0.0])
    np.testing.assert_array_equal(inc["H"], [-1.0, 0.0, 1.0, 0.0])
    assert sector["L"] == inc["L"] == 1.0


def test_nonlinear_channels_without_a_copy(parse):
    channels = observer_loop(parse, copy_nonlinearity=False).lower().nonlinear_channels()
    assert len(channels) == 1 and channels[0]["kind"] == "sector"
    np.testing.assert_array_equal(channels[0]["G"], [1.0, 0.0, 0.0, 0.0])


def test_no_nonlinearity_no_channels():
    assert lti_loop().lower().nonlinear_channels() == []


def test_nonlinear_channels_reproduce_the_nonlinear_vector_field(parse):
    """sum_j G_j phi~_j(H_j x) over the sector channels plus G_j (phi~_j(H_c x_c) - phi~_j(H x_p))
    over the incremental ones is exactly the psi-part of the closed-loop right-hand side."""
    low = observer_loop(parse).lower()
    x = np.array([0.7, -0.2, 0.4, 0.9])  # (x_p, x_f, x_c1, x_c2)
    phi = low.nonlinearity.phi_values
    # the psi terms of the closed loop: plant psi(x_p) - psi0, controller copy psi(x_c1) - psi0
    want = np.array([math.sin(0.7), 0.0, math.sin(0.4), 0.0])
    sector, inc = low.nonlinear_channels()
    got = sector["G"] * phi(np.array([sector["H"] @ x]))[0]
    got = got + inc["G"] * (phi(np.array([x[2]]))[0] - phi(np.array([x[0]]))[0])
    np.testing.assert_allclose(got, want, rtol=1e-15)
    assert inc["H"] @ x == pytest.approx(0.4 - 0.7)  # the argument of the increment bound L |H_c x_c - H x_p|


# --------------------------------------------------------------------------- augmented pair, deviation


def test_lowered_augmented_pair_uses_the_gain_absorbed_decoder():
    A, B, C = lti_loop().lower().augmented_pair()
    np.testing.assert_allclose(A, [[1.0, 0.0], [8.0, -4.0]], rtol=1e-15)  # B_f C_p = (4 * kappa 2) * 1
    np.testing.assert_array_equal(B, [[1.0], [0.0]])
    np.testing.assert_array_equal(C, [[0.0, 1.0]])


def test_deviation_from_the_target():
    low = lti_loop().lower()  # x_f_eq = 1, x_c_eq = 1.5
    dev = low.deviation(np.array([0.2]), np.array([0.0]), np.array([2.0]))
    np.testing.assert_allclose(dev, [0.2, -1.0, 0.5], rtol=1e-15)


def test_deviation_of_the_observer_loop(parse):
    low = observer_loop(parse).lower()  # x_f_eq = 0.5, x_c_eq = (0, 0.5)
    dev = low.deviation(np.array([-0.1]), np.array([0.5]), np.array([0.0, 0.0]))
    np.testing.assert_allclose(dev, [-0.1, 0.0, 0.0, -0.5], atol=1e-15)


@pytest.mark.parametrize("window, horizon, new, expected", [
    ((9.0, 10.0), 10.0, 100.0, (90.0, 100.0)),   # the last part of the run moves with it
    ((9.0, 10.0), 10.0, 2.0, (1.8, 2.0)),
    ((8.0, 10.0), 10.0, 5.0, (4.0, 5.0)),
    ((5.0, 6.0), 10.0, 100.0, (5.0, 6.0)),       # a window inside the run stays while it fits
    ((5.0, 6.0), 10.0, 5.5, (0.9 * 5.5, 5.5)),   # else the last tenth
    ((5.0, 6.0), 10.0, 10.0, (5.0, 6.0)),
])
def test_the_metric_window_follows_the_horizon(window, horizon, new, expected):
    from spikecert.model import window_for

    assert window_for(window, horizon, new) == pytest.approx(expected, rel=0, abs=0)
