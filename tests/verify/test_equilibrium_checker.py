"""The checker of check 0 (equilibrium): the disturbance every bound carries must be at
least the exact residual of the loop's equations at its target, proven from enclosures;
a float residual of 0.0 whose exact value is -5.55e-15 (fix24.1) is enclosed, and a
disturbance below it is refused, where the floating-point residual would accept it."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest

from spikecert.certify.checks import check_equilibrium as certify_equilibrium
from spikecert.certify.result import jsonable
from spikecert.tolerances import DEFAULT_TOLERANCES as TOL
from spikecert.verify.claims import check_equilibrium, residual_enclosures

TOL_DOC = jsonable(dataclasses.asdict(TOL))


@pytest.fixture
def rounded(make_loop):
    """fix24.1: x' = -0.2 x + u, y = x + 1000, decoder 10 / (s + 10), u = -0.1 y_hat + 100:
    the residual computes to 0.0, the exact one of those floats is 100 - 1000 fl(0.1)."""
    loop = make_loop([[-0.2]], [[1.0]], [[1.0]], [[-10.0]], [[10.0]], [[1.0]], D_c=[[-0.1]], u0=[100.0],
                     y0=[1000.0])
    low = loop.lower()
    res = certify_equilibrium(low, TOL)
    return low, dataclasses.replace(res, data=jsonable(res.data))  # as a certificate stores it


def _exact_plant_residual(low) -> Fraction:
    sensor = low.link_into("yhat")
    x_f = [Fraction(float(v)) for v in sensor.x_eq]
    yhat = sum(Fraction(float(c)) * x for c, x in zip(sensor.filter[2][0], x_f))
    u = Fraction(float(low.D_c[0, 0])) * yhat + Fraction(float(low.u0[0]))
    return Fraction(float(low.B_p[0, 0])) * u


def test_the_exact_residual_lies_in_its_enclosure_though_float_computes_0(rounded):
    low, _ = rounded
    assert low.residuals["plant"][0] == 0.0
    exact = _exact_plant_residual(low)
    assert abs(float(exact)) > 5e-15
    e = residual_enclosures(low)["plant"]
    mid, rad = Fraction(float(e.mid[0, 0])), Fraction(float(e.rad[0, 0]))
    assert mid - rad <= exact <= mid + rad and float(rad) < 1e-12


def test_the_carried_disturbance_verifies(rounded):
    low, res = rounded
    c = check_equilibrium(low, res, TOL_DOC, "sensor")
    assert c.status == "verified" and c.rule == "bound" and c.verified <= c.certified


def test_a_disturbance_below_the_exact_residual_is_refused(rounded):
    low, res = rounded
    d = list(res.data["disturbance"])
    exact = abs(float(_exact_plant_residual(low)))
    d[0] = exact * (1 - 1e-6)  # above the float residual 0.0: a float check would accept it
    assert d[0] > abs(low.residuals["plant"][0])
    c = check_equilibrium(low, dataclasses.replace(res, data={**res.data, "disturbance": d}), TOL_DOC, "sensor")
    assert c.status == "failed" and "below the exact residual's enclosure" in c.detail


@pytest.mark.parametrize("key", ["u_eq", "x_c_eq"])
def test_another_target_is_refused(rounded, key):
    low, res = rounded
    data = dict(res.data)
    data[key] = list(np.asarray(data[key], float) + 1e-9) if len(data[key]) else [1.0]
    c = check_equilibrium(low, dataclasses.replace(res, data=data), TOL_DOC, "sensor")
    assert c.status == "failed" and f"the certificate's {key} is not the target" in c.detail


def test_a_failed_check_claims_nothing(rounded):
    low, res = rounded
    c = check_equilibrium(low, dataclasses.replace(res, status="fail"), TOL_DOC, "sensor")
    assert c.status == "unchecked"
