"""The equilibrium tolerance (issue 24, defect 11; THEORY 3.0).

A loop whose u0 was computed in double precision (by a solver: a residual of ~1e-12, far
above the rounding of the residual's own computation) is accepted, and every bound carries
the residual as a constant disturbance; a genuine offset (1e-6) is refused.  A residual at
rounding level is carried too, with its rounding limit: its exact value need not be the
computed one (fix24.1)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from spikecert.certify import certify
from spikecert.certify.checks import check_equilibrium, equilibrium_limits, equilibrium_offset
from spikecert.tolerances import DEFAULT_TOLERANCES as TOL

Y0 = 2.7
A_C, B_C, C_C, D_C = np.array([[-5.0]]), np.array([[1.0]]), np.array([[-2.0]]), np.array([[-1.0]])
#: u0 holding x_p = 0 with the output offset y0 = 2.7: u0 = -(C_c x_c* + D_c y_hat*),
#: x_c* = -A_c^-1 B_c y_hat*, computed in double precision as a user would.
U0 = float(-(C_C @ np.linalg.solve(A_C, -B_C @ [Y0]) + D_C @ [Y0])[0])


def _loop(make_loop, du: float = 0.0):
    """x'' = -2 x - 3 x' + u, y = x + y0; decoder 10 / (s + 10); controller
    x_c' = -5 x_c + y_hat, u = -2 x_c - y_hat + u0."""
    return make_loop([[0.0, 1.0], [-2.0, -3.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[-10.0]], [[10.0]], [[1.0]],
                     A_c=A_C, B_c=B_C, C_c=C_C, D_c=D_C, u0=[U0 + du], y0=[Y0])


def test_a_u0_solved_in_double_precision_is_at_rounding_level(make_loop):
    low = _loop(make_loop).lower()
    res = check_equilibrium(low, TOL)
    assert res.status == "pass" and "at rounding level" in res.detail
    # still carried: |r| + its rounding limit (the exact residual lies within the limit)
    _, rounding, _ = equilibrium_limits(low, TOL)  # per row
    expected = np.concatenate([np.abs(low.residuals[k]) + rounding[k] for k in ("plant", "decoder", "controller")])
    assert np.all(expected > 0)
    np.testing.assert_allclose(res.data["disturbance"], expected, rtol=1e-12)
    np.testing.assert_array_equal(equilibrium_offset(low, TOL), res.data["disturbance"])


def test_a_residual_computed_as_zero_is_carried_with_its_rounding_limit(make_loop):
    """fix24.1: x' = -0.2 x + u, y = x + 1000, decoder 10 / (s + 10), u = -0.1 y_hat + 100.
    The residual computes to 0.0, but the exact residual of those floats is
    100 - 1000 fl(0.1) = -5.55e-15 and the exact equilibrium x_p* = -1.85e-14: the
    continuous baseline's ultimate bound and b must cover it (they were 0.0)."""
    loop = make_loop([[-0.2]], [[1.0]], [[1.0]], [[-10.0]], [[10.0]], [[1.0]], D_c=[[-0.1]], u0=[100.0],
                     y0=[1000.0])
    low = loop.lower()
    assert low.residuals["plant"][0] == 0.0  # what float64 computes
    a, d, u0, y0 = (Fraction(v) for v in (-0.2, -0.1, 100.0, 1000.0))
    x_star = -(d * y0 + u0) / (a + d)  # x' = a x + d (x + y0) + u0 = 0, the filter at y
    assert abs(float(x_star)) > 1.8e-14
    cert = certify(loop, initial_conditions=[[0.1]], horizon=10.0, window=(9.0, 10.0))
    assert cert.passed
    base = cert.bounds[0]
    assert base.continuous
    assert base.ultimate_bound_xp >= abs(float(x_star)) and base.envelope.b >= abs(float(x_star))
    assert base.ultimate_bound_xp < 1e-9  # a rounding-size term, not a loss


def _certify(loop):
    return certify(loop, initial_conditions=[[0.1, 0.0]], horizon=10.0, window=(9.0, 10.0))


def test_a_solver_tolerance_offset_is_accepted_and_carried_by_every_bound(make_loop):
    exact, offset = _loop(make_loop), _loop(make_loop, 7.8e-13)
    low = offset.lower()
    assert abs(low.residuals["plant"][1]) > 1e-13  # above the rounding-level limit: refused before
    check = check_equilibrium(low, TOL)
    assert check.status == "pass" and check.data["disturbance"] is not None
    assert "every bound carries |r| + its rounding limit as a constant disturbance" in check.detail
    assert "above rounding level" in check.detail
    c0, c1 = _certify(exact), _certify(offset)
    assert c0.passed and c1.passed
    base0, base1 = c0.bounds[0], c1.bounds[0]  # the continuous baseline
    assert 0.0 < base0.ultimate_bound_xp < 1e-12  # the rounding limit alone
    # With the constant force r the baseline settles at X* = -A^-1 r: its x_p is below the bound.
    A = low.linear_blocks()["A"]
    r = np.concatenate([low.residuals[k] for k in ("plant", "decoder", "controller")])
    x_star = -np.linalg.solve(A, r)[:2]
    assert 0 < np.linalg.norm(x_star) <= base1.ultimate_bound_xp <= 1e-9
    assert base1.envelope.b >= np.linalg.norm(x_star)
    for b0, b1 in zip(c0.bounds[1:], c1.bounds[1:]):
        assert b1.ultimate_bound_xp >= b0.ultimate_bound_xp and b1.envelope.b >= b0.envelope.b
        assert b1.tight.ebox.x_p_equilibrium_offset_sup is not None


def test_a_genuine_offset_is_refused(make_loop):
    low = _loop(make_loop, 1e-6).lower()
    res = check_equilibrium(low, TOL)
    assert res.status == "fail" and res.margin < 0
    assert "the target is not an equilibrium: the plant derivative is 1e-06 there" in res.detail
    assert equilibrium_offset(low, TOL) is None
    cert = _certify(_loop(make_loop, 1e-6))
    assert not cert.certified and [c.id for c in cert.failed()] == ["equilibrium"]


PENDULUM = """
version = 1
name = "damped pendulum with a solver's u0"
[plant]
A = [[0, 1], [-1, -1]]
B = [[0], [1]]
C = "eye(2)"
[plant.nonlinearity]
G = [[0], [1]]
H = [[1, 0]]
phi = ["0.4*sin(z)"]
lipschitz = [0.4]
[encoder]
amplitude_ratio = 1
[decoder]
A = "-10*eye(2)"
B = "10*eye(2)"
C = "eye(2)"
[controller]
type = "lti"
D = [[-1, -1]]
u0 = [{u0}]
[analysis]
thresholds = [0.01]
[simulation]
horizon = 10
window = [9, 10]
initial_conditions = [[0.2, 0]]
"""


def test_the_iss_lmi_route_carries_the_offset_too(tmp_path):
    """A nonlinear loop (ISS LMI envelope): u0 = 3e-12 instead of 0.  Every verified LMI
    solution is used at the rate (1 - eta) lambda with the offset as one more input
    group, eta at most 1e-6 (the share of Young's inequality that minimises the settled
    level): the envelope decays that little slower and its b is no smaller."""
    from spikecert.spec import load_spec

    certs = []
    for u0 in ("0", "3e-12"):
        path = tmp_path / f"pendulum_{u0}.toml"
        path.write_text(PENDULUM.format(u0=u0))
        certs.append(certify(load_spec(path)))
    exact, offset = certs
    assert exact.passed and offset.passed
    d0 = exact.check("equilibrium").data["disturbance"]
    d1 = offset.check("equilibrium").data["disturbance"]
    assert np.linalg.norm(d1) > np.linalg.norm(d0) > 0
    for b0, b1 in zip(exact.bounds, offset.bounds):
        assert (1 - TOL.equilibrium_offset_rate) * b0.envelope.sigma <= b1.envelope.sigma <= b0.envelope.sigma
        assert b1.envelope.b >= b0.envelope.b and b1.ultimate_bound_xp >= b0.ultimate_bound_xp


LOCAL_PENDULUM = """
version = 1
name = "damped pendulum, phi = z - sin z proven on [-1, 1] only, u0 from a solver"
[plant]
A = [[0, 1], [-1, -1]]
B = [[0], [1]]
C = "eye(2)"
[plant.nonlinearity]
G = [[0], [1]]
H = [[1, 0]]
phi = ["z - sin(z)"]
lipschitz = [0.46]
region = [[-1, 1]]
[encoder]
amplitude_ratio = 1
[decoder]
A = "-10*eye(2)"
B = "10*eye(2)"
C = "eye(2)"
[controller]
type = "lti"
D = [[-1, -1]]
u0 = [{u0}]
[analysis]
thresholds = [0.01]
[simulation]
horizon = 10
window = [9, 10]
grid = [{{ start = -0.5, stop = 0.5, num = 5 }}, 0]
x_f0 = 0
x_c0 = 0
"""


def test_region_invariance_is_solved_for_room_with_the_offset_too(tmp_path):
    """fix24.1: the initial set |x_p1(0)| <= 0.5 needs the dissipation LMI solved for room
    (tests/certify/test_acceptance.py, half width 0.5).  With a u0 off by 3e-12 that
    re-solve was skipped (the solutions carry the offset as one more input group), and
    region invariance failed where the exact loop passed; now the room is solved for with
    the LMI's own groups and the offset's Young step applied to each solution found."""
    from spikecert.spec import load_spec

    for u0 in ("0", "3e-12"):
        path = tmp_path / f"local_{u0}.toml"
        path.write_text(LOCAL_PENDULUM.format(u0=u0))
        cert = certify(load_spec(path))
        check = cert.check("region_invariance")
        assert check.status == "pass" and cert.passed, (u0, check.detail)
        for b in cert.bounds:
            inv = b.details.region_invariance
            assert inv.proven and inv.initial_level_max < inv.level and inv.ultimate_level < inv.level
