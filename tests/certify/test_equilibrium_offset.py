"""The equilibrium tolerance (issue 24, defect 11; THEORY 3.0).

A loop whose u0 was computed in double precision (by a solver: a residual of ~1e-12, far
above the rounding of the residual's own computation) is accepted, and every bound carries
the residual as a constant disturbance; a genuine offset (1e-6) is refused."""

from __future__ import annotations

import numpy as np

from spikecert.certify import certify
from spikecert.certify.checks import check_equilibrium, equilibrium_offset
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
    assert res.status == "pass" and res.data["disturbance"] is None
    assert equilibrium_offset(low, TOL) is None  # nothing for the bounds to carry


def _certify(loop):
    return certify(loop, initial_conditions=[[0.1, 0.0]], horizon=10.0, window=(9.0, 10.0))


def test_a_solver_tolerance_offset_is_accepted_and_carried_by_every_bound(make_loop):
    exact, offset = _loop(make_loop), _loop(make_loop, 7.8e-13)
    low = offset.lower()
    assert abs(low.residuals["plant"][1]) > 1e-13  # above the rounding-level limit: refused before
    check = check_equilibrium(low, TOL)
    assert check.status == "pass" and check.data["disturbance"] is not None
    assert "every bound carries them as a constant disturbance" in check.detail
    c0, c1 = _certify(exact), _certify(offset)
    assert c0.passed and c1.passed
    base0, base1 = c0.bounds[0], c1.bounds[0]  # the continuous baseline
    assert base0.ultimate_bound_xp == 0.0
    # With the constant force r the baseline settles at X* = -A^-1 r: its x_p is below the bound.
    A = low.linear_blocks()["A"]
    r = np.concatenate([low.residuals[k] for k in ("plant", "decoder", "controller")])
    x_star = -np.linalg.solve(A, r)[:2]
    assert 0 < np.linalg.norm(x_star) <= base1.ultimate_bound_xp <= 1e-9
    assert base1.envelope.b >= np.linalg.norm(x_star)
    for b0, b1 in zip(c0.bounds[1:], c1.bounds[1:]):
        assert b1.ultimate_bound_xp >= b0.ultimate_bound_xp and b1.envelope.b >= b0.envelope.b
        assert "x_p_equilibrium_offset_sup" in b1.tight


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
    solution is used at the rate (1 - 1e-6) lambda with the offset as one more input
    group: the envelope decays that little slower and its b is no smaller."""
    from spikecert.spec import load_spec

    certs = []
    for u0 in ("0", "3e-12"):
        path = tmp_path / f"pendulum_{u0}.toml"
        path.write_text(PENDULUM.format(u0=u0))
        certs.append(certify(load_spec(path)))
    exact, offset = certs
    assert exact.passed and offset.passed
    assert exact.check("equilibrium").data["disturbance"] is None
    assert offset.check("equilibrium").data["disturbance"] is not None
    for b0, b1 in zip(exact.bounds, offset.bounds):
        assert b1.envelope.sigma == (1 - TOL.equilibrium_offset_rate) * b0.envelope.sigma
        assert b1.envelope.b >= b0.envelope.b and b1.ultimate_bound_xp >= b0.ultimate_bound_xp
