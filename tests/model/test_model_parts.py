"""The parts of the loop as data (spikecert/model/parts.py, links.py, signals.py): Plant,
Nonlinearity, Encoder, Decoder, the two controllers and Signal.  Every bad input is a
SpecError whose message names the place (``plant.B``) and what was expected; the
Encoder's error box is THEORY section 2."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import re

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.model import Decoder, Encoder, LTIController, Nonlinearity, ObserverController, Plant, Signal

EYE2 = [[1.0, 0.0], [0.0, 1.0]]
B2 = [[0.0], [1.0]]
C2 = [[1.0, 0.0]]


@contextlib.contextmanager
def raises_spec(message: str, path: str):
    """``pytest.raises`` for a SpecError with exactly ``message``, located at ``path``."""
    with pytest.raises(SpecError, match="^" + re.escape(message) + "$") as info:
        yield info
    assert info.value.path == path


# --------------------------------------------------------------------------- Plant


def test_plant_dimensions_and_defaults():
    plant = Plant(A=EYE2, B=B2, C=C2)
    assert (plant.n_p, plant.n_u, plant.n_y, plant.n_d) == (2, 1, 1, 0)
    assert plant.F.shape == (2, 0)
    np.testing.assert_array_equal(plant.y0, [0.0])
    np.testing.assert_array_equal(plant.psi0(), [0.0, 0.0])
    assert plant.nonlinearity is None and plant.state_names is None


def test_plant_scalars_are_1x1_and_an_empty_f_is_no_disturbance():
    plant = Plant(A=-1, B=2, C=3, F=[])
    np.testing.assert_array_equal(plant.A, [[-1.0]])
    np.testing.assert_array_equal(plant.B, [[2.0]])
    np.testing.assert_array_equal(plant.C, [[3.0]])
    assert plant.F.shape == (1, 0) and plant.n_d == 0


def test_plant_is_immutable_and_does_not_alias_its_input():
    A = np.array([[1.0, 2.0], [3.0, 4.0]])
    plant = Plant(A=A, B=B2, C=C2)
    A[0, 0] = 99.0
    assert plant.A[0, 0] == 1.0
    assert plant.A.dtype == np.float64
    with pytest.raises(ValueError, match="read-only"):
        plant.A[0, 0] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        plant.A = np.eye(2)


@pytest.mark.parametrize(("kwargs", "message", "path"), [
    (dict(A=[[1.0, 2.0]], B=[[1.0]], C=[[1.0, 0.0]]), "plant.A: is 1x2; expected a square matrix", "plant.A"),
    (dict(A=EYE2, B=[[1.0]], C=C2), "plant.B: is 1x1; expected shape 2x*", "plant.B"),
    (dict(A=EYE2, B=B2, C=[[1.0, 0.0, 0.0]]), "plant.C: is 1x3; expected shape *x2", "plant.C"),
    (dict(A=EYE2, B=B2, C=C2, F=[[1.0]]), "plant.F: is 1x1; expected shape 2x*", "plant.F"),
    (dict(A=EYE2, B=B2, C=C2, y0=[1.0, 2.0]), "plant.y0: has length 2; expected length 1", "plant.y0"),
    (dict(A=EYE2, B=B2, C=C2, y0=[[1.0, 2.0], [3.0, 4.0]]), "plant.y0: has 2 dimensions; expected a vector",
     "plant.y0"),
    (dict(A="abc", B=B2, C=C2), "plant.A: is not a numeric matrix (found 'abc'); expected a nested list of numbers",
     "plant.A"),
    (dict(A=[[1.0, 2.0], [3.0]], B=B2, C=C2),
     "plant.A: is not a numeric matrix (found [[1.0, 2.0], [3.0]]); expected a nested list of numbers", "plant.A"),
    (dict(A=[[math.nan, 0.0], [0.0, 1.0]], B=B2, C=C2), "plant.A: has non-finite entries; expected finite numbers",
     "plant.A"),
    (dict(A=EYE2, B=[[0.0], [math.inf]], C=C2), "plant.B: has non-finite entries; expected finite numbers", "plant.B"),
    (dict(A=[[[1.0]]], B=B2, C=C2), "plant.A: has 3 dimensions; expected a 2-D matrix (list of rows)", "plant.A"),
    (dict(A=[1.0, 2.0], B=B2, C=C2), "plant.A: has 1 dimensions; expected a 2-D matrix (list of rows)", "plant.A"),
    (dict(A=EYE2, B=B2, C=C2, y0=["a"]), "plant.y0: is not a numeric vector (found ['a']); expected a list of numbers",
     "plant.y0"),
    (dict(A=EYE2, B=B2, C=C2, state_names=("x",)), "plant.states: has 1 names; expected 2 names", "plant.states"),
])
def test_plant_rejects_bad_matrices_naming_the_expected_form(kwargs, message, path):
    with raises_spec(message, path):
        Plant(**kwargs)


def test_plant_rejects_an_object_that_is_not_a_matrix():
    with pytest.raises(SpecError, match=r"^plant\.C: is not a numeric matrix \(found <object object at .*\); "
                                        r"expected a nested list of numbers$"):
        Plant(A=EYE2, B=B2, C=object())


def test_plant_rejects_a_nonlinearity_of_another_state_size(parse):
    nl = Nonlinearity(offset=np.zeros(1), G=[[1.0]], H=[[1.0]], phi=(parse("sin(z)"),), lipschitz=[1.0])
    with raises_spec("plant.nonlinearity.offset: has length 1; expected length n_p = 2", "plant.nonlinearity.offset"):
        Plant(A=EYE2, B=B2, C=C2, nonlinearity=nl)


# --------------------------------------------------------------------------- Nonlinearity


def test_nonlinearity_value_is_offset_plus_g_times_the_increment_of_phi(parse):
    """psi(x) = psi_0 + G (phi(H x) - phi(0)) (model docstring), by hand at one point:
    H x = pi/2 + pi/2 = pi, cos(pi) - cos(0) = -2, G (-2) = (-4, 0), + (0.5, -1)."""
    nl = Nonlinearity(offset=np.array([0.5, -1.0]), G=[[2.0], [0.0]], H=[[1.0, 1.0]], phi=(parse("cos(z)"),),
                      lipschitz=[1.0])
    assert nl.m == 1
    np.testing.assert_allclose(nl.phi0(), [1.0])
    np.testing.assert_allclose(nl.phi_values(np.array([math.pi])), [-1.0], atol=1e-15)
    np.testing.assert_allclose(nl(np.array([math.pi / 2, math.pi / 2])), [-3.5, -1.0], atol=1e-15)
    np.testing.assert_allclose(nl(np.zeros(2)), [0.5, -1.0])  # psi(0) = psi_0


def test_nonlinearity_with_two_components(parse):
    nl = Nonlinearity(offset=np.zeros(2), G=EYE2, H=[[1.0, 0.0], [0.0, 2.0]],
                      phi=(parse("z**2"), parse("tanh(z) + 3")), lipschitz=[4.0, 1.0])
    x = np.array([1.5, 0.25])
    np.testing.assert_allclose(nl(x), [2.25, math.tanh(0.5)], rtol=1e-15)
    np.testing.assert_allclose(nl.phi0(), [0.0, 3.0])


@pytest.mark.parametrize(("change", "message", "path"), [
    (dict(G=[[1.0]]), "plant.nonlinearity.G: is 1x1; expected shape 2x1", "plant.nonlinearity.G"),
    (dict(H=[[1.0, 0.0, 0.0]]), "plant.nonlinearity.H: is 1x3; expected shape 1x2", "plant.nonlinearity.H"),
    (dict(lipschitz=[1.0, 2.0]), "plant.nonlinearity.lipschitz: has length 2; expected length 1",
     "plant.nonlinearity.lipschitz"),
    (dict(lipschitz=[-0.5]), "plant.nonlinearity.lipschitz: has a negative entry; expected Lipschitz constants >= 0",
     "plant.nonlinearity.lipschitz"),
    (dict(lipschitz=[math.nan]), "plant.nonlinearity.lipschitz: has non-finite entries; expected finite numbers",
     "plant.nonlinearity.lipschitz"),
])
def test_nonlinearity_rejects_bad_structure(parse, change, message, path):
    kwargs = dict(offset=np.zeros(2), G=[[1.0], [0.0]], H=[[1.0, 0.0]], phi=(parse("sin(z)"),), lipschitz=[1.0])
    with raises_spec(message, path):
        Nonlinearity(**{**kwargs, **change})


def test_nonlinearity_phi_must_be_a_function_of_z_only(parse):
    with raises_spec("plant.nonlinearity.phi[1]: uses ['t', 'y']; expected an expression of the scalar z only",
                     "plant.nonlinearity.phi[1]"):
        Nonlinearity(offset=np.zeros(1), G=[[1.0, 1.0]], H=[[1.0], [1.0]],
                     phi=(parse("sin(z)"), parse("z*t + y")), lipschitz=[1.0, 1.0])


def test_nonlinearity_accepts_a_list_offset_like_every_other_field(parse):
    nl = Nonlinearity(offset=[0.5, -1.0], G=[[1.0], [0.0]], H=[[1.0, 0.0]], phi=(parse("sin(z)"),), lipschitz=[1.0])
    np.testing.assert_array_equal(nl.offset, [0.5, -1.0])
    assert nl.offset.dtype == np.float64 and not nl.offset.flags.writeable
    np.testing.assert_allclose(nl(np.array([math.pi / 2, 0.0])), [1.5, -1.0], rtol=1e-15)


@pytest.mark.parametrize(("offset", "message"), [
    ("abc", "plant.nonlinearity.offset: is not a numeric vector (found 'abc'); expected a list of numbers"),
    ([[0.0, 1.0], [2.0, 3.0]], "plant.nonlinearity.offset: has 2 dimensions; expected a vector"),
    ([math.inf, 0.0], "plant.nonlinearity.offset: has non-finite entries; expected finite numbers"),
])
def test_nonlinearity_rejects_a_bad_offset_naming_it(parse, offset, message):
    with raises_spec(message, "plant.nonlinearity.offset"):
        Nonlinearity(offset=offset, G=[[1.0], [0.0]], H=[[1.0, 0.0]], phi=(parse("sin(z)"),), lipschitz=[1.0])


# --------------------------------------------------------------------------- Encoder


def test_encoder_defaults_are_amplitude_equal_threshold_and_zero_potentials():
    enc = Encoder(thresholds=[[0.1, 0.2], [0.3, 0.4]])
    assert enc.n_y == 2
    np.testing.assert_array_equal(enc.amplitudes, enc.thresholds)
    np.testing.assert_array_equal(enc.initial_potential, np.zeros((2, 2)))
    np.testing.assert_array_equal(enc.ratios, np.ones((2, 2)))


def test_encoder_a_flat_pair_is_one_channel():
    enc = Encoder(thresholds=[0.1, 0.2])
    assert enc.n_y == 1
    np.testing.assert_array_equal(enc.thresholds, [[0.1, 0.2]])


def test_encoder_ratios_are_amplitude_over_threshold_per_neuron():
    enc = Encoder(thresholds=[[0.1, 0.2], [0.5, 0.5]], amplitudes=[[0.2, 0.6], [0.25, 0.25]])
    np.testing.assert_allclose(enc.ratios, [[2.0, 3.0], [0.5, 0.5]], rtol=1e-15)


def test_error_box_by_hand():
    """E_i = (xi_i1 - xi_i1(0)) - (xi_i2 - xi_i2(0)) with xi_il in [0, Delta_il] (THEORY section 2):
    channel 0 (Delta = 0.1, 0.2; xi(0) = 0.05, 0.1): [-0.05 - 0.1, 0.05 + 0.1] = [-0.15, 0.15];
    channel 1 (Delta = 0.3, 0.4; xi(0) = 0): [-Delta_2, Delta_1] = [-0.4, 0.3]."""
    enc = Encoder(thresholds=[[0.1, 0.2], [0.3, 0.4]], initial_potential=[[0.05, 0.1], [0.0, 0.0]])
    lo, hi = enc.error_box()
    np.testing.assert_allclose(lo, [-0.15, -0.4], rtol=1e-15)
    np.testing.assert_allclose(hi, [0.15, 0.3], rtol=1e-15)


def test_error_box_is_the_range_of_e_over_the_potential_box():
    """Every E reachable with xi in [0, Delta] lies in the box, and its corners are reached."""
    th = np.array([[0.3, 0.7]])
    xi0 = np.array([[0.1, 0.6]])
    lo, hi = Encoder(thresholds=th, amplitudes=2 * th, initial_potential=xi0).error_box()
    g1, g2 = np.meshgrid(np.linspace(0, 0.3, 31), np.linspace(0, 0.7, 71))
    E = (g1 - xi0[0, 0]) - (g2 - xi0[0, 1])
    assert E.min() == pytest.approx(lo[0], abs=1e-15)
    assert E.max() == pytest.approx(hi[0], abs=1e-15)
    assert hi[0] - lo[0] == pytest.approx(th.sum(), rel=1e-15)  # width Delta_1 + Delta_2 whatever xi(0)


@pytest.mark.parametrize(("kwargs", "message", "path"), [
    (dict(thresholds=[0.1, 0.2, 0.3]),
     "encoder.thresholds: has shape (1, 3); expected n_y x 2 (positive, negative neuron per channel)",
     "encoder.thresholds"),
    (dict(thresholds=[[[0.1, 0.2]]]),
     "encoder.thresholds: has shape (1, 1, 2); expected n_y x 2 (positive, negative neuron per channel)",
     "encoder.thresholds"),
    (dict(thresholds=[[0.1, 0.0]]), "encoder.thresholds: has a threshold <= 0; expected positive thresholds",
     "encoder.thresholds"),
    (dict(thresholds=[[0.1, -1.0]]), "encoder.thresholds: has a threshold <= 0; expected positive thresholds",
     "encoder.thresholds"),
    (dict(thresholds=[[0.1, 0.1]], amplitudes=[[0.1]]),
     "encoder.amplitudes: must be positive with the shape of the thresholds (found [[0.1]])", "encoder.amplitudes"),
    (dict(thresholds=[[0.1, 0.1]], amplitudes=[[0.1, -0.1]]),
     "encoder.amplitudes: must be positive with the shape of the thresholds (found [[0.1, -0.1]])",
     "encoder.amplitudes"),
    (dict(thresholds=[[0.1, 0.1]], initial_potential=[0.0, 0.0, 0.0]),
     "encoder.initial_potential: has shape (3,); expected shape (1, 2)", "encoder.initial_potential"),
    (dict(thresholds=[[0.1, 0.1]], initial_potential=[[0.05, 0.2]]),
     "encoder.initial_potential: is outside [0, threshold] (found [[0.05, 0.2]]); expected 0 <= xi(0) <= Delta",
     "encoder.initial_potential"),
    (dict(thresholds=[[0.1, 0.1]], initial_potential=[[-0.01, 0.0]]),
     "encoder.initial_potential: is outside [0, threshold] (found [[-0.01, 0.0]]); expected 0 <= xi(0) <= Delta",
     "encoder.initial_potential"),
])
def test_encoder_rejects_bad_arrays_naming_the_expected_form(kwargs, message, path):
    with raises_spec(message, path):
        Encoder(**kwargs)


def test_encoder_rejects_a_nan_threshold():
    with pytest.raises(SpecError, match=r"^encoder\.thresholds: .*expected positive thresholds$"):
        Encoder(thresholds=[[math.nan, 0.1]])


NON_NUMERIC = [([["a", 0.1]], "is not a numeric array (found [['a', 0.1]])"),
               ([[0.1, 0.1j]], "is not a numeric array (found [[0.1, 0.1j]])")]


@pytest.mark.parametrize(("field", "value", "message"), [
    *[(field, value, message) for field in ("thresholds", "amplitudes", "initial_potential")
      for value, message in NON_NUMERIC],
    ("thresholds", None, "is not a numeric array but None (a missing value)"),  # None is the others' default
])
def test_encoder_non_numeric_input_is_a_spec_error_naming_the_field(field, value, message):
    kwargs: dict = dict(thresholds=[[0.1, 0.1]])
    kwargs[field] = value
    with raises_spec(f"encoder.{field}: {message}; expected n_y x 2 numbers (positive, negative neuron per channel)",
                     f"encoder.{field}"):
        Encoder(**kwargs)


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_encoder_rejects_a_non_finite_initial_potential(value):
    with raises_spec(f"encoder.initial_potential: has a potential that is not finite (found [[{value}, 0.0]]); "
                     "expected 0 <= xi(0) <= Delta", "encoder.initial_potential"):
        Encoder(thresholds=[[0.1, 0.1]], initial_potential=[[value, 0.0]])


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
def test_encoder_non_finite_threshold_message_says_not_finite(value):
    with raises_spec(f"encoder.thresholds: has a threshold that is not finite (found [[{value}, 0.1]]); "
                     "expected positive thresholds", "encoder.thresholds"):
        Encoder(thresholds=[[value, 0.1]])


# --------------------------------------------------------------------------- Decoder


def test_decoder_dimensions():
    dec = Decoder(A=[[-1.0, 0.0], [0.0, -2.0]], B=[[1.0], [2.0]], C=[[1.0, 1.0], [0.0, 1.0], [1.0, 0.0]])
    assert dec.n_f == 2 and dec.B.shape == (2, 1) and dec.C.shape == (3, 2)


@pytest.mark.parametrize(("kwargs", "message", "path"), [
    (dict(A=[[-1.0], [-2.0]], B=[[1.0], [1.0]], C=[[1.0]]), "decoder.A: is 2x1; expected a square matrix",
     "decoder.A"),
    (dict(A=[[-1.0, 0.0], [0.0, -2.0]], B=[[1.0]], C=EYE2), "decoder.B: is 1x1; expected shape 2x*", "decoder.B"),
    (dict(A=[[-1.0, 0.0], [0.0, -2.0]], B=B2, C=[[1.0]]), "decoder.C: is 1x1; expected shape *x2", "decoder.C"),
    (dict(A=[[-1.0]], B=[[math.inf]], C=[[1.0]]), "decoder.B: has non-finite entries; expected finite numbers",
     "decoder.B"),
])
def test_decoder_rejects_bad_matrices(kwargs, message, path):
    with raises_spec(message, path):
        Decoder(**kwargs)


# --------------------------------------------------------------------------- controllers


def test_static_lti_controller_has_empty_state_matrices_sized_by_d():
    ctrl = LTIController(A=[], B=[], C=[], D=[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    assert ctrl.A.shape == (0, 0) and ctrl.B.shape == (0, 3) and ctrl.C.shape == (2, 0)
    np.testing.assert_array_equal(ctrl.u0, [0.0, 0.0])


def test_dynamic_lti_controller_keeps_its_matrices():
    ctrl = LTIController(A=[[-1.0]], B=[[2.0, 3.0]], C=[[4.0]], D=[[0.5, 0.25]], u0=[1.5])
    np.testing.assert_array_equal(ctrl.B, [[2.0, 3.0]])
    np.testing.assert_array_equal(ctrl.u0, [1.5])


@pytest.mark.parametrize(("kwargs", "message", "path"), [
    (dict(A=[[-1.0, 0.0]], B=[[1.0]], C=[[1.0]], D=[[0.0]]), "controller.A: is 1x2; expected a square matrix",
     "controller.A"),
    (dict(A=[[-1.0]], B=[[1.0, 2.0]], C=[[1.0]], D=[[0.0]]), "controller.B: is 1x2; expected shape 1x1",
     "controller.B"),
    (dict(A=[[-1.0]], B=[[1.0]], C=[[1.0], [2.0]], D=[[0.0]]), "controller.C: is 2x1; expected shape 1x1",
     "controller.C"),
    (dict(A=[], B=[], C=[], D=[1.0, 2.0]), "controller.D: has 1 dimensions; expected a 2-D matrix (list of rows)",
     "controller.D"),
    (dict(A=[], B=[], C=[], D=[[1.0]], u0=[1.0, 2.0]), "controller.u0: has length 2; expected length 1",
     "controller.u0"),
])
def test_lti_controller_rejects_inconsistent_matrices(kwargs, message, path):
    with raises_spec(message, path):
        LTIController(**kwargs)


@pytest.mark.parametrize(("kwargs", "message", "path"), [
    (dict(A=[], B=[[5.0]], C=[], D=[[1.0]]),
     "controller.B: is 1x1 but controller.A is empty (a static controller u = D y_hat + u0); expected an empty B "
     "([]), or a nonempty A for a dynamic controller", "controller.B"),
    (dict(A=np.zeros((0, 0)), B=np.zeros((0, 2)), C=[[1.0], [2.0]], D=[[1.0, 0.0], [0.0, 1.0]]),
     "controller.C: is 2x1 but controller.A is empty (a static controller u = D y_hat + u0); expected an empty C "
     "([]), or a nonempty A for a dynamic controller", "controller.C"),
    (dict(A=[], B="abc", C=[], D=[[1.0]]),
     "controller.B: is not a numeric matrix (found 'abc'); expected a nested list of numbers", "controller.B"),
    (dict(A=[[1.0, 2.0], [3.0]], B=[], C=[], D=[[1.0]]),
     "controller.A: is not a numeric matrix (found [[1.0, 2.0], [3.0]]); expected a nested list of numbers",
     "controller.A"),
])
def test_static_lti_controller_refuses_a_nonempty_b_or_c(kwargs, message, path):
    with raises_spec(message, path):
        LTIController(**kwargs)


def test_static_lti_controller_accepts_empty_b_and_c_of_any_empty_shape():
    ctrl = LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 2)), C=np.zeros((3, 0)), D=np.ones((3, 2)))
    assert ctrl.A.shape == (0, 0) and ctrl.B.shape == (0, 2) and ctrl.C.shape == (3, 0)


def test_observer_controller_defaults():
    ctrl = ObserverController(K=[[1.0, 2.0, 3.0]], L=[[1.0], [2.0], [3.0]])
    np.testing.assert_array_equal(ctrl.u0, [0.0])
    assert ctrl.copy_nonlinearity is True and ctrl.design == {}


@pytest.mark.parametrize(("kwargs", "message", "path"), [
    (dict(K=[[1.0, 2.0, 3.0]], L=[[1.0], [2.0]]), "controller.L: is 2x1; expected shape 3x*", "controller.L"),
    (dict(K=[[1.0, 2.0]], L=[[1.0], [2.0]], u0=[0.0, 0.0]), "controller.u0: has length 2; expected length 1",
     "controller.u0"),
    (dict(K=[1.0, 2.0], L=[[1.0], [2.0]]), "controller.K: has 1 dimensions; expected a 2-D matrix (list of rows)",
     "controller.K"),
    (dict(K=[[1.0, math.nan]], L=[[1.0], [2.0]]), "controller.K: has non-finite entries; expected finite numbers",
     "controller.K"),
])
def test_observer_controller_rejects_inconsistent_gains(kwargs, message, path):
    with raises_spec(message, path):
        ObserverController(**kwargs)


# --------------------------------------------------------------------------- Signal


def test_zero_signal():
    sig = Signal.zero(3)
    assert sig.n == 3 and sig.is_zero()
    np.testing.assert_array_equal(sig.values(1.7), [0.0, 0.0, 0.0])
    assert Signal.zero(0).n == 0 and Signal.zero(0).is_zero()


def test_signal_values_evaluate_each_channel_at_t(parse):
    sig = Signal(expressions=(None, parse("0.5*sin(2*pi*t)"), parse("t**2 + 1")), bounds=(0.0, None, 3.0))
    assert sig.n == 3 and not sig.is_zero()
    np.testing.assert_allclose(sig.values(0.25), [0.0, 0.5, 1.0625], rtol=1e-15)


def test_a_declared_nonzero_bound_is_not_a_zero_signal():
    assert not Signal(expressions=(None,), bounds=(0.1,)).is_zero()
    assert not Signal(expressions=(None,), bounds=(None,)).is_zero()


BOUND = "expected a finite bound >= 0 on sup|s(t)|, or None to derive it from the expression"


def test_signal_stores_tuples_and_float_bounds(parse):
    sig = Signal(expressions=[None, parse("sin(t)")], bounds=[np.float32(0.5), None])
    assert sig.expressions == (None, parse("sin(t)")) and sig.bounds == (0.5, None)
    assert type(sig.bounds[0]) is float


@pytest.mark.parametrize(("kwargs", "message", "path"), [
    (dict(expressions=(None,), bounds=(0.0, 1.0)),
     "signal.bounds: has 2 entries; expected one per channel of signal.expressions (1): a bound or None",
     "signal.bounds"),
    (dict(expressions=(None, None), bounds=()),
     "signal.bounds: has 0 entries; expected one per channel of signal.expressions (2): a bound or None",
     "signal.bounds"),
    (dict(expressions=(None,), bounds=0.1),
     "signal.bounds: is of type float; expected a tuple with one entry per channel", "signal.bounds"),
    (dict(expressions="sin(t)", bounds=(None,)),
     "signal.expressions: is of type str; expected a tuple with one entry per channel", "signal.expressions"),
])
def test_signal_rejects_bounds_of_another_length(kwargs, message, path):
    with raises_spec(message, path):
        Signal(**kwargs)


@pytest.mark.parametrize(("bound", "message"), [
    (-1.0, f"is negative (found -1.0); {BOUND}"),
    (-1e-300, f"is negative (found -1e-300); {BOUND}"),
    (math.nan, f"is not finite (found nan); {BOUND}"),
    (math.inf, f"is not finite (found inf); {BOUND}"),
    ("0.1", f"is of type str (found '0.1'); {BOUND}"),
    (True, f"is of type bool (found True); {BOUND}"),
])
def test_signal_rejects_a_negative_bound(bound, message):
    """A negative declared bound on sup|s| would be taken for a bound tighter than any true one."""
    with raises_spec(f"signal.bounds[1]: {message}", "signal.bounds[1]"):
        Signal(expressions=(None, None), bounds=(0.0, bound))


def test_signal_rejects_an_expression_that_is_not_parsed(parse):
    with raises_spec("signal.expressions[0]: is of type str (found 'sin(t)'); expected a parsed expression "
                     "(spikecert.expr.parse_expr): an expression of t, or None for a zero channel",
                     "signal.expressions[0]"):
        Signal(expressions=("sin(t)",), bounds=(None,))
    with raises_spec("signal.expressions[1]: uses ['x', 'z']; expected an expression of t, or None for a zero "
                     "channel", "signal.expressions[1]"):
        Signal(expressions=(None, parse("sin(t) + x*z")), bounds=(None, None))


def test_nonlinearity_phi_must_be_a_parsed_expression():
    with raises_spec("plant.nonlinearity.phi[0]: is of type str (found 'sin(z)'); expected a parsed expression "
                     "(spikecert.expr.parse_expr): an expression of the scalar z only", "plant.nonlinearity.phi[0]"):
        Nonlinearity(offset=[0.0], G=[[1.0]], H=[[1.0]], phi=("sin(z)",), lipschitz=[1.0])
