"""Contracts of the kernel's helpers, each alone (``spikecert.simulate._kernels``):
the Dormand-Prince step and its error estimate, step-size control, dense output, the
crossing scan of one step and the jump."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from simloops import open_loop

from spikecert.simulate import _kernels as K
from spikecert.simulate import simulate_one
from spikecert.simulate._assemble import assemble
from spikecert.simulate.simulator import _work

ROTATION = np.array([[0.0, 1.0], [-1.0, 0.0]])


def linear(M):
    """OdeModel of s' = M s and a work record for it (no nonlinearity, no input)."""
    n = M.shape[0]
    empty_i, empty_f = np.zeros(0, np.int64), np.zeros(0)
    ode = K.OdeModel(M=np.array(M, float), kvec=np.zeros(n), E_nl=np.zeros((n, 0)), H_nl=np.zeros((0, n)),
                     phi0=empty_f, phi_prog=empty_i, E_ext=np.zeros((n, 0)), ext_ptr=np.zeros(1, np.int64),
                     ext_a=empty_f, ext_w=empty_f, ext_ph=empty_f, ext_gen=empty_i,
                     code_all=empty_i, code_off=np.zeros(1, np.int64), consts_all=empty_f,
                     const_off=np.zeros(1, np.int64),
                     sp=K.Waves(np.zeros(n + 1, np.int64), empty_f, empty_f, empty_f),
                     hp=K.Waves(np.zeros(1, np.int64), empty_f, empty_f, empty_f))
    wk = K.KernelWork(K=np.zeros((7, n)), s_new=np.zeros(n), s_tmp=np.zeros(n), ext_buf=np.zeros(0),
                      vbuf=np.zeros(1), stack=np.zeros(1), Q=np.zeros((n, 4)), cy=np.zeros((0, 5)),
                      pa=np.zeros((0, 1)), pb=np.zeros((0, 1)), pj=np.zeros((0, 1)),
                      ps=np.zeros((0, 1), np.int64), npc=np.zeros(0, np.int64), t_cross=np.zeros(0),
                      l_cross=np.zeros(0, np.int64), dfs=np.zeros((K.DFS_CAP, 2)), gamma=np.zeros(0),
                      acc=np.zeros(2), held=np.zeros((0, 2)), xi_scan=np.zeros((0, 2)),
                      clamped=np.zeros((0, 2)))
    return ode, wk


def dp_step(M, s, h, t=0.0, rtol=1e-6, atol=1e-6):
    ode, wk = linear(M)
    s = np.array(s, float)
    K._rhs(ode, t, s, wk, 0)
    err = K._dp_step(ode, t, h, t + h, s, rtol, atol, wk)
    return err, wk


def test_rhs_is_the_linear_field():
    ode, wk = linear(ROTATION)
    K._rhs(ode, 0.0, np.array([2.0, 3.0]), wk, 4)
    assert np.array_equal(wk.K[4], [3.0, -2.0])


@pytest.mark.parametrize("M", [ROTATION, np.array([[-1.0, 0.5], [0.0, -3.0]])])
def test_dp_step_against_the_exact_solution(M):
    """s_new = expm(M h) s0 up to the local error O(h^6); K[6] = M s_new (FSAL); the
    embedded error estimate is of order h^5 (halving h divides it by about 32)."""
    s0 = np.array([1.0, -0.5])
    h = 0.05  # |lambda h| <= 0.15: local error ~1e-9, a wrong coefficient gives >= 1e-6
    err, wk = dp_step(M, s0, h)
    exact = expm(M * h) @ s0
    np.testing.assert_allclose(wk.s_new, exact, rtol=0, atol=1e-8)
    np.testing.assert_allclose(wk.K[6], M @ wk.s_new, rtol=1e-15, atol=1e-15)
    err_half, _ = dp_step(M, s0, h / 2)
    assert 0 < err < 1 and 20 < err / err_half < 45


def test_dense_output_matches_the_exact_solution_inside_the_step():
    s0 = np.array([1.0, 0.0])
    h = 0.2
    _, wk = dp_step(ROTATION, s0, h)
    K._dense_matrix(wk.K, wk.Q)
    out = np.zeros(2)
    for theta in (0.0, 0.25, 0.5, 0.9):
        K._dense_state(s0, wk.Q, h, theta, out, 2)
        np.testing.assert_allclose(out, expm(ROTATION * theta * h) @ s0, rtol=0, atol=1e-7)
        assert math.isclose(K._dense_norm(s0, wk.Q, h, theta, 2), np.linalg.norm(out), rel_tol=1e-15)
    K._dense_state(s0, wk.Q, h, 1.0, out, 2)
    np.testing.assert_allclose(out, wk.s_new, rtol=0, atol=1e-15)


def test_step_size_factors():
    assert K._grow_factor(0.0, False) == K.MAX_FACTOR
    assert K._grow_factor(0.0, True) == 1.0  # no growth right after a rejection
    assert K._grow_factor(1.0, False) == K.SAFETY
    assert K._shrink_factor(1e9) == K.MIN_FACTOR
    assert K._shrink_factor(math.nan) == K.MIN_FACTOR and K._shrink_factor(math.inf) == K.MIN_FACTOR
    assert K.MIN_FACTOR <= K._shrink_factor(2.0) < K.SAFETY
    assert K._clip_to_horizon(0.0, 0.5, 1.0) == (0.5, False)
    assert K._clip_to_horizon(0.25, 1.0, 1.0) == (0.75, True)
    assert K._clip_to_horizon(0.0, 1.0 - 1e-14, 1.0) == (1.0, True)  # no sliver step before T


def test_accepted_step_rejects_until_the_error_is_small():
    M = np.array([[-50.0]])
    ode, wk = linear(M)
    s = np.array([1.0])
    K._rhs(ode, 0.0, s, wk, 0)
    ist = np.zeros(K.N_IST, np.int64)
    status, h, err, last, rejected = K._accepted_step(ode, 0.0, 1.0, 10.0, s, 1e-9, 1e-11, ist, wk)
    assert status == K.STATUS_DONE and rejected and not last
    assert ist[K.J_REJECTED] > 0 and err <= 1.0 and h < 0.1
    assert math.isclose(wk.s_new[0], math.exp(-50.0 * h), rel_tol=1e-8)
    status, h, *_ = K._accepted_step(ode, 0.0, 1.0, 0.5, s, 1e-3, 1e-3, np.zeros(K.N_IST, np.int64), wk)
    assert h <= 0.5


def test_accepted_step_reports_a_nonfinite_field():
    ode, wk = linear(np.array([[math.nan]]))
    s = np.array([1.0])
    K._rhs(ode, 0.0, s, wk, 0)
    status, *_ = K._accepted_step(ode, 0.0, 0.1, 1.0, s, 1e-9, 1e-11, np.zeros(K.N_IST, np.int64), wk)
    assert status == K.STATUS_NONFINITE


def test_initial_step_guess():
    assert K._initial_step(np.zeros(2), np.zeros(2), 1e-9, 1e-11, 0.1) == 1e-6
    h = K._initial_step(np.array([1.0, 1.0]), np.array([2.0, 2.0]), 1e-6, 1e-6, 1.0)
    assert math.isclose(h, 0.005, rel_tol=1e-12)
    assert K._initial_step(np.array([1.0]), np.array([1e-3]), 1e-6, 1e-6, 0.1) == 0.1


def encoder(y, threshold=0.01):
    """The encoder and work arrays of n_y channels; the caller sets the quartics."""
    n_y = len(y)
    loop = open_loop(y, noise=(None,) * n_y, threshold=threshold, A_f=-np.eye(n_y), B_f=np.eye(n_y))
    asm = assemble(loop.lower(), continuous=False, max_step=0.1, signal_dt=2e-4, piece_capacity=64, atol=1e-11)
    return asm.encoder, _work(asm, 64)


def test_scan_finds_the_earliest_crossing_of_all_channels():
    """Channel 0 (y = 1) crosses at 0.01, channel 1 (y = 2) at 0.005: the step is cut
    at 0.005, and channel 0's crossing is not part of that jump."""
    enc, wk = encoder([1.0, 2.0])
    wk.cy[:] = 0.0
    wk.cy[0, 0], wk.cy[1, 0] = 1.0, 2.0
    xi = np.zeros((2, 2))
    t_best, lim = K._scan_step(K.IAF_PAIR.scan, 0.0, 0.1, 0.1, 1e-12, xi, enc, wk)
    assert lim == 0.1 and math.isclose(t_best, 0.005, rel_tol=1e-14)
    assert wk.t_cross[1] == t_best and wk.l_cross[1] == 0
    assert wk.t_cross[0] > t_best + 1e-12  # 0.01, or not searched beyond t_best + merge_tol
    assert np.all(xi == 0.0)  # the scan does not move the potentials


def test_scan_locates_a_crossing_on_a_monotone_potential():
    """y = theta^2 over a step of h = 0.5 (negative neuron: y = -theta^2): xi_2 reaches
    Delta at tau with h (tau/h)^3 / 3 = Delta."""
    h, delta = 0.5, 0.01
    enc, wk = encoder([0.0], threshold=delta)
    wk.cy[:] = 0.0
    wk.cy[0, 2] = -1.0
    t_best, lim = K._scan_step(K.IAF_PAIR.scan, 0.0, h, h, 1e-12, np.zeros((1, 2)), enc, wk)
    assert wk.l_cross[0] == 1
    assert math.isclose(t_best, h * (3.0 * delta / h) ** (1.0 / 3.0), rel_tol=1e-14)


def test_scan_no_crossing_returns_inf():
    enc, wk = encoder([0.1, -0.1])
    wk.cy[:] = 0.0
    wk.cy[0, 0], wk.cy[1, 0] = 0.1, -0.1
    t_best, lim = K._scan_step(K.IAF_PAIR.scan, 0.0, 0.05, 0.05, 1e-12, np.zeros((2, 2)), enc, wk)
    assert t_best == math.inf and lim == 0.05


def test_simultaneous_crossings_are_one_jump():
    """Two channels with the same input and threshold cross together: every jump
    fires both (one event per pair of spikes, identical spike times)."""
    tr = simulate_one(open_loop([1.0, 1.0], noise=(None, None), threshold=0.01, A_f=-np.eye(2),
                                B_f=np.eye(2)), [0.0], horizon=0.2, window=(0.0, 0.2), n_record=2)
    n = tr.spike_counts[0, 0]
    assert n == tr.spike_counts[1, 0] == tr.events.t.size >= 19
    assert np.array_equal(tr.spike_times[0][0], tr.spike_times[1][0])


def test_several_crossings_of_one_neuron_in_what_would_be_one_step():
    """y = 1, Delta = 0.01: spikes at k Delta, none missed although a step may be 0.1
    long (each crossing cuts the step and the scan restarts there)."""
    tr = simulate_one(open_loop([1.0], threshold=0.01), [0.0], horizon=0.5, window=(0.0, 0.5), n_record=2)
    t = tr.spike_times[0][0]
    np.testing.assert_allclose(t, 0.01 * np.arange(1, t.size + 1), rtol=1e-12)
    assert t.size in (49, 50) and tr.spike_counts[0, 1] == 0
