"""Plant.from_statespace: python-control systems in, continuous-time LTI plants out
(issue 8, defect 13): discrete time and unknown types are refused with a SpecError that
says what was found and what to give instead; a transfer function is realized."""

from __future__ import annotations

import control
import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.model import Plant

A, B, C, D = [[0.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]


@pytest.mark.parametrize("dt", [0, None])
def test_continuous_time_statespace_is_accepted(dt):
    plant = Plant.from_statespace(control.ss(A, B, C, D, dt=dt))
    np.testing.assert_array_equal(plant.A, A)
    np.testing.assert_array_equal(plant.B, B)
    np.testing.assert_array_equal(plant.C, C)


@pytest.mark.parametrize(("dt", "shown"), [(0.01, "dt = 0.01"), (True, "dt = True")])
def test_discrete_time_statespace_is_refused(dt, shown):
    with pytest.raises(SpecError, match="is a discrete-time system") as info:
        Plant.from_statespace(control.ss(A, B, C, D, dt=dt))
    text = str(info.value)
    assert shown in text
    assert "a continuous-time system (dt = 0" in text
    assert info.value.path == "plant"


def test_discrete_time_transfer_function_is_refused():
    with pytest.raises(SpecError, match=r"is a discrete-time system.*dt = 0\.1"):
        Plant.from_statespace(control.tf([1.0], [1.0, 0.5], dt=0.1))


def transfer_at(plant: Plant, s: complex) -> np.ndarray:
    n = plant.A.shape[0]
    return plant.C @ np.linalg.solve(s * np.eye(n) - plant.A, plant.B)


@pytest.mark.parametrize(("num", "den"), [([1.0], [1.0, 2.0, 3.0]), ([2.0, 1.0], [1.0, 0.0, -4.0, 0.5]),
                                          ([5.0], [1.0, 0.0])])
def test_transfer_function_is_realized_with_the_same_transfer_function(num, den):
    tf = control.tf(num, den)
    plant = Plant.from_statespace(tf)
    assert plant.A.shape == (len(den) - 1, len(den) - 1)
    assert (plant.n_u, plant.n_y) == (1, 1)
    for s in (0.3 + 1.1j, -0.7 + 2.0j, 1.5 - 0.2j):
        expected = np.polyval(num, s) / np.polyval(den, s)
        np.testing.assert_allclose(transfer_at(plant, s)[0, 0], expected, rtol=1e-10)


def test_non_proper_transfer_function_is_refused():
    with pytest.raises(SpecError, match="is a non-proper transfer function") as info:
        Plant.from_statespace(control.tf([1.0, 0.0, 0.0], [1.0, 1.0]))
    assert "strictly proper" in str(info.value)


def test_biproper_transfer_function_is_refused_for_its_feedthrough():
    with pytest.raises(SpecError, match="feedthrough"):
        Plant.from_statespace(control.tf([1.0, 0.0], [1.0, 1.0]))


def nonlinear_system():
    return control.nlsys(lambda t, x, u, p: -x + u, lambda t, x, u, p: x,
                         states=1, inputs=1, outputs=1)


@pytest.mark.parametrize(("sys", "name"), [(nonlinear_system(), "NonlinearIOSystem"),
                                           (np.eye(2), "ndarray"), ((A, B, C), "tuple"),
                                           (None, "NoneType")])
def test_other_types_are_refused_naming_type_and_accepted_types(sys, name):
    with pytest.raises(SpecError, match=f"is a {name}") as info:
        Plant.from_statespace(sys)
    text = str(info.value)
    assert "control.StateSpace" in text and "control.TransferFunction" in text
    assert info.value.path == "plant"


def test_mimo_transfer_function_is_realized_or_refused_with_what_to_do():
    tf = control.tf([[[1.0], [2.0]]], [[[1.0, 1.0], [1.0, 3.0]]])  # 1 output, 2 inputs
    try:
        plant = Plant.from_statespace(tf)
    except SpecError as exc:  # python-control converts MIMO transfer functions only with slycot
        assert "slycot" in str(exc) and "control.StateSpace" in str(exc)
        return
    s = 0.3 + 1.1j
    np.testing.assert_allclose(transfer_at(plant, s), [[1 / (s + 1), 2 / (s + 3)]], rtol=1e-10)
