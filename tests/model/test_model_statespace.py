"""Plant.from_statespace as the python-control entry point of the model: a system in,
a loop that certifies out (the refusals are in tests/spec/test_plant_from_statespace.py)."""

from __future__ import annotations

import control
import numpy as np
import pytest

import spikecert
from spikecert import SpecError
from spikecert.certify import certify


def test_plant_from_statespace_builds_a_certifiable_loop():
    sys = control.ss([[0.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    plant = spikecert.Plant.from_statespace(sys)
    np.testing.assert_array_equal(plant.A, [[0.0, 1.0], [2.0, 0.0]])
    assert (plant.n_p, plant.n_u, plant.n_y) == (2, 1, 1)
    decoder = spikecert.Decoder(A=[[-20.0]], B=[[20.0]], C=[[1.0]])
    ctrl = spikecert.design_observer_controller(plant, decoder, [-2, -3, -4], [-5, -6, -7])
    loop = spikecert.ClosedLoop(plant=plant, encoder=spikecert.Encoder(thresholds=[[0.01, 0.01]]),
                                decoder=decoder, controller=ctrl, noise=spikecert.Signal.zero(1),
                                disturbance=spikecert.Signal.zero(0))
    cert = certify(loop)
    assert cert.certified
    assert cert.bounds[1].ultimate_bound_xp > 0


def test_plant_from_statespace_rejects_feedthrough():
    sys = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.5]])
    with pytest.raises(SpecError, match="feedthrough"):
        spikecert.Plant.from_statespace(sys)


def test_plant_from_statespace_passes_keyword_arguments_on():
    sys = control.ss([[-1.0, 0.0], [0.0, -2.0]], [[1.0], [1.0]], [[1.0, 1.0]], [[0.0]])
    plant = spikecert.Plant.from_statespace(sys, F=[[1.0], [0.0]], y0=[0.5], state_names=("a", "b"))
    np.testing.assert_array_equal(plant.F, [[1.0], [0.0]])
    np.testing.assert_array_equal(plant.y0, [0.5])
    assert plant.state_names == ("a", "b") and plant.n_d == 1
    with pytest.raises(SpecError, match=r"plant\.y0: has length 2; expected length 1"):
        spikecert.Plant.from_statespace(sys, y0=[0.5, 0.5])
