"""numba kernels of the exact hybrid simulator (THEORY sections 1 and 2).

One kernel, :func:`run_kernel`, advances one trajectory of the closed loop

    s' = M s + k + E_nl (phi(H_nl s) - phi(0)) + E_ext v(t),    s = (x_p, x_f, x_c)

with an adaptive Dormand-Prince 5(4) integrator and Shampine's quartic dense output.
In spiking mode the encoder lives outside the integrator: over every accepted step the
outputs y_i(t) = C_y,i s(t) + y0_i + w_i(t) are known in closed form (a quartic of the
dense output plus the known noise), so the membrane potentials

    xi_i1(t) = xi_i1(t_k) + int_{t_k}^t max(0, y_i),   xi_i2 likewise with -y_i

are integrated piecewise between the sign changes of y_i (isolated by an exclusion
test that bounds the variation of y_i on an interval, then located by Illinois
regula falsi).  On a sign-constant piece the integral is exact (antiderivatives of
the quartic and of the sinusoids) or, for a noise formula that is not a sum of
sinusoids, 8-point Gauss-Legendre on pieces no longer than ``signal_dt``.  Each
potential is nondecreasing, so the first threshold crossing of a neuron in a step is
the unique root of a monotone function, located by safeguarded Newton to machine
precision; the step is cut at the earliest crossing of all neurons, every neuron
crossing within ``merge_tol`` of it fires with it (one jump), the decoder jumps by
x_f+ = x_f + B_f Gamma and the integrator restarts there.  A step therefore never
contains two firings of one neuron, and no spike is missed or merged by the
integrator.

Everything is preallocated by the caller (:mod:`spikecert.simulate.simulator`); the
kernel returns a status code instead of raising, and can be resumed after a
``STATUS_BUFFER_FULL`` once the caller has grown the spike/event buffers.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .program import run_packed

__all__ = [
    "KernelModel",
    "KernelState",
    "KernelWork",
    "KernelOutput",
    "run_kernel",
    "eval_program",
]

# ---------------------------------------------------------------------------------------
# Data layout (namedtuples of arrays; the kernel mutates the arrays in place).

KernelModel = namedtuple(
    "KernelModel",
    [
        "M", "kvec",                       # linear part and constant term of s'
        "E_nl", "H_nl", "phi0", "phi_prog",  # componentwise nonlinearities phi_j((H_nl s)_j)
        "E_ext",                           # input matrix of the exogenous signals v(t)
        "ext_ptr", "ext_a", "ext_w", "ext_ph", "ext_gen",   # v(t): sinusoid table + programs
        "C_y", "y0",                       # encoder input y = C_y s + y0 + w
        "w_ptr", "w_a", "w_w", "w_ph", "w_gen", "w_leaf",   # w(t) per channel
        "thr", "amp", "J",                 # thresholds, amplitudes (n_y x 2), jump matrix
        "code_all", "code_off", "consts_all", "const_off",  # packed expression programs
    ],
)
"""The compiled closed loop.  A signal table (``*_ptr`` CSR over channels, amplitude,
omega, phase) holds every sum of sinusoids; ``*_gen[i] >= 0`` names the packed program
of a channel that is not one.  ``w_leaf[i]`` is the longest piece the root isolation
of channel i may leave unsplit (``inf`` when the channel has no noise)."""

KernelState = namedtuple("KernelState", ["s", "f", "xi", "counts", "I", "st", "ist"])
"""Resumable state: smooth state, its derivative, membrane potentials (n_y x 2), spike
counts, int_0^t y_i, and the float/int scalars indexed by ``S_*``/``J_*``."""

KernelWork = namedtuple(
    "KernelWork",
    ["K", "s_new", "s_tmp", "ext_buf", "vbuf", "stack", "Q", "cy",
     "pa", "pb", "pj", "ps", "npc", "t_cross", "l_cross", "dfs", "gamma", "acc"],
)
"""Scratch arrays: RK stages (7 x n), dense-output matrix Q (n x 4), output quartics
(n_y x 5), per-channel sign-constant pieces (start, end, integral, sign; n_y x P),
their count, crossing time and neuron per channel (0, 1, or 2 = both), the bisection
stack, Gamma, and the two running piece integrals of a channel scan."""

KernelOutput = namedtuple(
    "KernelOutput",
    ["spikes", "ev_t", "ev_I", "ev_xi", "grid_dt", "rec_t", "rec_x", "extra_t"],
)
"""Spike times (n_y x 2 x capacity), optional jump records (time, int y, xi after the
jump), the metric grid spacing (1-array), decimated record times/states, and extra
metric instants (the window ends)."""

# Config (float64) indices.
C_T_END, C_RTOL, C_ATOL, C_HMAX, C_WIN_LO, C_WIN_HI = 0, 1, 2, 3, 4, 5
C_ENV_C, C_ENV_SIGMA, C_ENV_X0, C_ENV_B, C_MERGE_TOL, C_MAX_RATE, C_ZENO_BURST = 6, 7, 8, 9, 10, 11, 12
N_CFG = 13
# Config (int64) indices.
I_SPIKING, I_ENVELOPE, I_EVENTS, I_NP = 0, 1, 2, 3
N_ICFG = 4
# Float state indices.
S_T, S_H, S_WMAX, S_MARGIN, S_MARGIN_T = 0, 1, 2, 3, 4
N_ST = 5
# Int state indices.
J_STARTED, J_NEED_F, J_GRID, J_REC, J_EXTRA, J_NEV, J_STEPS, J_REJECTED, J_FAIL = 0, 1, 2, 3, 4, 5, 6, 7, 8
N_IST = 9

STATUS_DONE = 0
STATUS_BUFFER_FULL = 1
STATUS_ZENO = 2
STATUS_NONFINITE = 3
STATUS_STEP_UNDERFLOW = 4

DFS_CAP = 96  # bisection stack of the root isolation (depth <= 94 halvings)

# ---------------------------------------------------------------------------------------
# Dormand-Prince 5(4) (Dormand and Prince 1980) with the dense output of
# Shampine (1986), coefficients as in scipy.integrate.RK45.

DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
DP_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
])
DP_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
DP_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
DP_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])
_gl_x, _gl_w = np.polynomial.legendre.leggauss(8)
GL_X = 0.5 * (_gl_x + 1.0)  # nodes on [0, 1]
GL_W = 0.5 * _gl_w

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
EPS = np.finfo(np.float64).eps

_JIT = dict(cache=True, nogil=True, error_model="numpy")


# ---------------------------------------------------------------------------------------
# Signals and the right-hand side.

@njit(**_JIT)
def eval_program(k, mdl, value, wk):
    """Program ``k`` of the model's bundle at the scalar ``value`` (slot 0)."""
    wk.vbuf[0] = value
    return run_packed(k, mdl.code_all, mdl.code_off, mdl.consts_all, mdl.const_off, wk.vbuf, wk.stack)


@njit(**_JIT)
def _signal(i, t, ptr, a, w, ph, gen, mdl, wk):
    """Channel i of a signal table at time t."""
    v = 0.0
    for k in range(ptr[i], ptr[i + 1]):
        v += a[k] * math.cos(w[k] * t + ph[k])
    if gen[i] >= 0:
        v += eval_program(gen[i], mdl, t, wk)
    return v


@njit(**_JIT)
def _rhs(t, s, out, mdl, wk):
    """out = s'(t, s) (module docstring)."""
    n = s.shape[0]
    for i in range(n):
        acc = mdl.kvec[i]
        for j in range(n):
            acc += mdl.M[i, j] * s[j]
        out[i] = acc
    for j in range(mdl.H_nl.shape[0]):
        z = 0.0
        for q in range(n):
            z += mdl.H_nl[j, q] * s[q]
        val = eval_program(mdl.phi_prog[j], mdl, z, wk) - mdl.phi0[j]
        for i in range(n):
            out[i] += mdl.E_nl[i, j] * val
    n_ext = mdl.E_ext.shape[1]
    if n_ext:
        for k in range(n_ext):
            wk.ext_buf[k] = _signal(k, t, mdl.ext_ptr, mdl.ext_a, mdl.ext_w, mdl.ext_ph, mdl.ext_gen, mdl, wk)
        for i in range(n):
            acc = 0.0
            for k in range(n_ext):
                acc += mdl.E_ext[i, k] * wk.ext_buf[k]
            out[i] += acc


@njit(**_JIT)
def _rk_step(t, s, f, h, rtol, atol, mdl, wk):
    """One Dormand-Prince step of size h from (t, s) with s'(t) = f.

    Fills the stages ``wk.K`` (row 6 = s'(t + h, s_new), first-same-as-last) and
    ``wk.s_new``; returns the RMS error norm (<= 1 accepts).
    """
    n = s.shape[0]
    K = wk.K
    for i in range(n):
        K[0, i] = f[i]
    for stage in range(1, 6):
        for i in range(n):
            acc = 0.0
            for j in range(stage):
                acc += DP_A[stage, j] * K[j, i]
            wk.s_tmp[i] = s[i] + h * acc
        _rhs(t + DP_C[stage] * h, wk.s_tmp, K[stage], mdl, wk)
    for i in range(n):
        acc = 0.0
        for j in range(6):
            acc += DP_B[j] * K[j, i]
        wk.s_new[i] = s[i] + h * acc
    _rhs(t + h, wk.s_new, K[6], mdl, wk)
    err = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(7):
            acc += DP_E[j] * K[j, i]
        scale = atol + rtol * max(abs(s[i]), abs(wk.s_new[i]))
        e = h * acc / scale
        err += e * e
    return math.sqrt(err / n)


@njit(**_JIT)
def _initial_step(t, s, f, rtol, atol, h_max, mdl, wk):
    """Starting step (Hairer, Norsett and Wanner, Solving ODEs I, II.4)."""
    n = s.shape[0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        scale = atol + rtol * abs(s[i])
        d0 += (s[i] / scale) ** 2
        d1 += (f[i] / scale) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, h_max)
    for i in range(n):
        wk.s_tmp[i] = s[i] + h0 * f[i]
    _rhs(t + h0, wk.s_tmp, wk.K[1], mdl, wk)
    d2 = 0.0
    for i in range(n):
        scale = atol + rtol * abs(s[i])
        d2 += ((wk.K[1, i] - f[i]) / scale) ** 2
    d2 = math.sqrt(d2 / n) / h0
    if max(d1, d2) <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100.0 * h0, h1, h_max)


@njit(**_JIT)
def _dense_matrix(h, wk):
    """Q = K' P: s(t + theta h) = s + h sum_k Q[:, k] theta^(k+1)."""
    n = wk.Q.shape[0]
    for i in range(n):
        for k in range(4):
            acc = 0.0
            for j in range(7):
                acc += wk.K[j, i] * DP_P[j, k]
            wk.Q[i, k] = acc


@njit(**_JIT)
def _dense_state(s_old, h, theta, out, m, wk):
    """First m components of the dense output at theta into out."""
    for i in range(m):
        q = wk.Q[i]
        out[i] = s_old[i] + h * theta * (q[0] + theta * (q[1] + theta * (q[2] + theta * q[3])))


@njit(**_JIT)
def _dense_norm(s_old, h, theta, m, wk):
    """Euclidean norm of the first m components of the dense output at theta."""
    acc = 0.0
    for i in range(m):
        q = wk.Q[i]
        v = s_old[i] + h * theta * (q[0] + theta * (q[1] + theta * (q[2] + theta * q[3])))
        acc += v * v
    return math.sqrt(acc)


# ---------------------------------------------------------------------------------------
# Encoder outputs over one step: y_i(t) = quartic(theta) + w_i(t), theta = (t - t0)/h.

@njit(**_JIT)
def _output_quartics(s, h, mdl, wk):
    """Coefficients (in theta) of C_y s(theta) + y0 for every channel."""
    n = s.shape[0]
    for c in range(mdl.C_y.shape[0]):
        acc = mdl.y0[c]
        for i in range(n):
            acc += mdl.C_y[c, i] * s[i]
        wk.cy[c, 0] = acc
        for k in range(4):
            acc = 0.0
            for i in range(n):
                acc += mdl.C_y[c, i] * wk.Q[i, k]
            wk.cy[c, k + 1] = h * acc


@njit(**_JIT)
def _y(c, t, t0, h, mdl, wk):
    """y_c(t) inside the current step."""
    th = (t - t0) / h
    p = wk.cy[c]
    return (((p[4] * th + p[3]) * th + p[2]) * th + p[1]) * th + p[0] + _signal(
        c, t, mdl.w_ptr, mdl.w_a, mdl.w_w, mdl.w_ph, mdl.w_gen, mdl, wk)


@njit(**_JIT)
def _y_integral(c, a, b, t0, h, mdl, wk):
    """int_a^b y_c: exact for a sum of sinusoids, 8-point Gauss-Legendre otherwise."""
    if mdl.w_gen[c] >= 0:
        width = b - a
        acc = 0.0
        for k in range(8):
            acc += GL_W[k] * _y(c, a + GL_X[k] * width, t0, h, mdl, wk)
        return acc * width
    p = wk.cy[c]
    ta = (a - t0) / h
    tb = (b - t0) / h
    pa = ta * (p[0] + ta * (p[1] / 2 + ta * (p[2] / 3 + ta * (p[3] / 4 + ta * p[4] / 5))))
    pb = tb * (p[0] + tb * (p[1] / 2 + tb * (p[2] / 3 + tb * (p[3] / 4 + tb * p[4] / 5))))
    acc = h * (pb - pa)
    for k in range(mdl.w_ptr[c], mdl.w_ptr[c + 1]):
        om = mdl.w_w[k]
        if om == 0.0:
            acc += mdl.w_a[k] * math.cos(mdl.w_ph[k]) * (b - a)
        else:  # sin(om b + ph) - sin(om a + ph), in the cancellation-free product form
            acc += (2.0 * mdl.w_a[k] / om) * math.cos(0.5 * om * (a + b) + mdl.w_ph[k]) * math.sin(0.5 * om * (b - a))
    return acc


@njit(**_JIT)
def _y_variation(c, m, r, t0, h, mdl, wk):
    """Upper bound of |y_c(t) - y_c(m)| for |t - m| <= r (inf for a generic formula)."""
    if mdl.w_gen[c] >= 0:
        return np.inf
    p = wk.cy[c]
    th = (m - t0) / h
    rho = r / h
    d4 = p[4]
    d3 = p[3] + 4.0 * p[4] * th
    d2 = p[2] + th * (3.0 * p[3] + 6.0 * p[4] * th)
    d1 = p[1] + th * (2.0 * p[2] + th * (3.0 * p[3] + 4.0 * p[4] * th))
    bound = rho * (abs(d1) + rho * (abs(d2) + rho * (abs(d3) + rho * abs(d4))))
    for k in range(mdl.w_ptr[c], mdl.w_ptr[c + 1]):
        bound += abs(mdl.w_a[k]) * min(2.0, mdl.w_w[k] * r)
    return bound


@njit(**_JIT)
def _root(c, a, b, fa, fb, t0, h, mdl, wk):
    """The sign change of y_c in [a, b] (fa fb < 0), Illinois regula falsi."""
    side = 0
    x = 0.5 * (a + b)
    for _ in range(200):
        x = (a * fb - b * fa) / (fb - fa)
        if not (a < x < b):
            x = 0.5 * (a + b)
        fx = _y(c, x, t0, h, mdl, wk)
        if fx == 0.0:
            return x
        if (fx > 0.0) == (fb > 0.0):
            b = x
            fb = fx
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a = x
            fa = fx
            if side == 1:
                fb *= 0.5
            side = 1
        if b - a <= 4.0 * EPS * max(abs(a), abs(b)) + 1e-300:
            break
    return x


@njit(**_JIT)
def _locate_crossing(c, pa, pb, sg, R, J, t0, h, mdl, wk):
    """The tau in [pa, pb] with sg int_pa^tau y_c = R (0 < R <= J = sg int_pa^pb y_c).

    The left side is nondecreasing with derivative sg y_c >= 0 on a sign-constant
    piece, so the root is unique: safeguarded Newton, bisection fallback.
    """
    lo = pa
    hi = pb
    tau = pa + (pb - pa) * (R / J)
    tau = min(max(tau, lo), hi)
    for _ in range(100):
        g = sg * _y_integral(c, pa, tau, t0, h, mdl, wk) - R
        if g == 0.0:
            return tau
        if g < 0.0:
            lo = tau
        else:
            hi = tau
        d = sg * _y(c, tau, t0, h, mdl, wk)
        nxt = tau - g / d if d > 0.0 else 0.5 * (lo + hi)
        if not (lo <= nxt <= hi):
            nxt = 0.5 * (lo + hi)
        if abs(nxt - tau) <= 2.0 * EPS * abs(tau) + 1e-300 or hi - lo <= 2.0 * EPS * abs(hi) + 1e-300:
            return nxt
        tau = nxt
    return hi


@njit(**_JIT)
def _add_piece(c, a, b, sg, t0, h, xi, acc, mdl, wk):
    """Store a sign-constant piece of channel c; return True when a neuron crosses in it.

    ``acc[l]`` accumulates the integrals of the pieces before it for neuron l.
    """
    n = wk.npc[c]
    J = 0.0 if sg == 0 else sg * _y_integral(c, a, b, t0, h, mdl, wk)
    wk.pa[c, n] = a
    wk.pb[c, n] = b
    wk.pj[c, n] = J
    wk.ps[c, n] = sg
    wk.npc[c] = n + 1
    if sg == 0:
        return False
    lo = 0 if sg > 0 else 1
    R = mdl.thr[c, lo] - xi[c, lo] - acc[lo]
    if J >= R:
        wk.t_cross[c] = _locate_crossing(c, a, b, sg, R, J, t0, h, mdl, wk)
        wk.l_cross[c] = lo
        return True
    acc[lo] += J
    return False


@njit(**_JIT)
def _sign(x):
    return 1 if x > 0.0 else (-1 if x < 0.0 else 0)


@njit(**_JIT)
def _scan_channel(c, ta, tb, t0, h, xi, acc, mdl, wk):
    """Split [ta, tb] into sign-constant pieces of y_c, left to right, until the first
    threshold crossing of either neuron of channel c.

    Returns the end of the scanned part: the crossing time (also in ``wk.t_cross[c]``),
    tb, or an earlier time when the piece buffer is full.
    """
    cap = wk.pa.shape[1]
    wk.npc[c] = 0
    wk.t_cross[c] = np.inf
    acc[0] = 0.0
    acc[1] = 0.0
    leaf = mdl.w_leaf[c] if mdl.w_gen[c] >= 0 else min(mdl.w_leaf[c], h / 64.0)
    wk.dfs[0, 0] = ta
    wk.dfs[0, 1] = tb
    sp = 1
    while sp > 0:
        if wk.npc[c] + 2 > cap:
            return wk.dfs[sp - 1, 0]
        sp -= 1
        a = wk.dfs[sp, 0]
        b = wk.dfs[sp, 1]
        m = 0.5 * (a + b)
        ym = _y(c, m, t0, h, mdl, wk)
        if abs(ym) > _y_variation(c, m, 0.5 * (b - a), t0, h, mdl, wk):
            if _add_piece(c, a, b, _sign(ym), t0, h, xi, acc, mdl, wk):
                return wk.t_cross[c]
            continue
        if b - a > leaf and sp + 2 <= DFS_CAP and a < m < b:
            wk.dfs[sp, 0] = m
            wk.dfs[sp, 1] = b
            wk.dfs[sp + 1, 0] = a
            wk.dfs[sp + 1, 1] = m
            sp += 2
            continue
        ya = _y(c, a, t0, h, mdl, wk)
        yb = _y(c, b, t0, h, mdl, wk)
        if (ya > 0.0 and yb < 0.0) or (ya < 0.0 and yb > 0.0):
            r = _root(c, a, b, ya, yb, t0, h, mdl, wk)
            if _add_piece(c, a, r, _sign(ya), t0, h, xi, acc, mdl, wk):
                return wk.t_cross[c]
            if _add_piece(c, r, b, _sign(yb), t0, h, xi, acc, mdl, wk):
                return wk.t_cross[c]
        else:  # no sign change at the ends of a short piece: sign of its integral
            if _add_piece(c, a, b, _sign(_y_integral(c, a, b, t0, h, mdl, wk)), t0, h, xi, acc, mdl, wk):
                return wk.t_cross[c]
    return tb


@njit(**_JIT)
def _advance_channel(c, ta, t_end, t0, h, xi, I, mdl, wk):
    """Add the integrals of the stored pieces over [ta, t_end] to xi[c] and I[c]."""
    for p in range(wk.npc[c]):
        a = wk.pa[c, p]
        if a >= t_end:
            break
        sg = wk.ps[c, p]
        if sg == 0:
            continue
        J = wk.pj[c, p] if wk.pb[c, p] <= t_end else sg * _y_integral(c, a, t_end, t0, h, mdl, wk)
        xi[c, 0 if sg > 0 else 1] += J
        if mdl.w_gen[c] >= 0:
            I[c] += sg * J
    if mdl.w_gen[c] < 0:  # the running integral, in one piece (independent of the split)
        I[c] += _y_integral(c, ta, t_end, t0, h, mdl, wk)


# ---------------------------------------------------------------------------------------
# Metrics and records.

@njit(**_JIT)
def _observe(t, norm, cfg, icfg, sv):
    """Window max of |x_p| and envelope margin c exp(-sigma t)|X0| + b - |x_p(t)|."""
    if cfg[C_WIN_LO] <= t <= cfg[C_WIN_HI] and norm > sv.st[S_WMAX]:
        sv.st[S_WMAX] = norm
    if icfg[I_ENVELOPE]:
        margin = cfg[C_ENV_C] * math.exp(-cfg[C_ENV_SIGMA] * t) * cfg[C_ENV_X0] + cfg[C_ENV_B] - norm
        if margin < sv.st[S_MARGIN]:
            sv.st[S_MARGIN] = margin
            sv.st[S_MARGIN_T] = t


@njit(**_JIT)
def _observe_segment(ta, tb, s_old, t0, h, cfg, icfg, sv, wk, out):
    """Metric grid points, extra instants and record times in (ta, tb] (dense output)."""
    n_p = icfg[I_NP]
    dt = out.grid_dt[0]
    k = sv.ist[J_GRID]
    while k * dt <= tb:
        tg = k * dt
        if tg > ta:
            _observe(tg, _dense_norm(s_old, h, (tg - t0) / h, n_p, wk), cfg, icfg, sv)
        k += 1
    sv.ist[J_GRID] = k
    k = sv.ist[J_EXTRA]
    while k < out.extra_t.shape[0] and out.extra_t[k] <= tb:
        te = out.extra_t[k]
        if te > ta:
            _observe(te, _dense_norm(s_old, h, (te - t0) / h, n_p, wk), cfg, icfg, sv)
        k += 1
    sv.ist[J_EXTRA] = k
    k = sv.ist[J_REC]
    while k < out.rec_t.shape[0] and out.rec_t[k] <= tb:
        _dense_state(s_old, h, (out.rec_t[k] - t0) / h, out.rec_x[k], n_p, wk)
        k += 1
    sv.ist[J_REC] = k


@njit(**_JIT)
def _state_norm(s, m):
    acc = 0.0
    for i in range(m):
        acc += s[i] * s[i]
    return math.sqrt(acc)


@njit(**_JIT)
def _fire(t, t_best, merge_tol, cfg, icfg, mdl, sv, wk, out):
    """Fire the neurons marked in wk.t_cross/l_cross within merge_tol of t_best, at t.

    Resets (xi -= Delta, floored at 0), records the spikes, applies the jump
    s += J Gamma and checks the Zeno guard.  Returns a status.
    """
    n_y = mdl.C_y.shape[0]
    status = STATUS_DONE
    for c in range(n_y):
        wk.gamma[c] = 0.0
        if wk.t_cross[c] > t_best + merge_tol:
            continue
        for lo in range(2):
            if wk.l_cross[c] != lo and wk.l_cross[c] != 2:
                continue
            sv.xi[c, lo] = max(sv.xi[c, lo] - mdl.thr[c, lo], 0.0)
            k = sv.counts[c, lo]
            out.spikes[c, lo, k] = t
            sv.counts[c, lo] = k + 1
            wk.gamma[c] += mdl.amp[c, 0] if lo == 0 else -mdl.amp[c, 1]
            if k + 1 > cfg[C_MAX_RATE] * t + cfg[C_ZENO_BURST]:
                status = STATUS_ZENO
                sv.ist[J_FAIL] = 2 * c + lo
    n = sv.s.shape[0]
    for i in range(n):
        acc = 0.0
        for c in range(n_y):
            acc += mdl.J[i, c] * wk.gamma[c]
        sv.s[i] += acc
    sv.ist[J_NEED_F] = 1
    if icfg[I_EVENTS]:
        e = sv.ist[J_NEV]
        out.ev_t[e] = t
        for c in range(n_y):
            out.ev_I[e, c] = sv.I[c]
            out.ev_xi[e, c, 0] = sv.xi[c, 0]
            out.ev_xi[e, c, 1] = sv.xi[c, 1]
        sv.ist[J_NEV] = e + 1
    return status


@njit(**_JIT)
def _buffers_full(icfg, sv, out):
    if icfg[I_EVENTS] and sv.ist[J_NEV] >= out.ev_t.shape[0]:
        return True
    cap = out.spikes.shape[2]
    for c in range(sv.counts.shape[0]):
        if sv.counts[c, 0] >= cap or sv.counts[c, 1] >= cap:
            return True
    return False


# ---------------------------------------------------------------------------------------
# The trajectory kernel.

@njit(**_JIT)
def run_kernel(mdl, cfg, icfg, sv, wk, out):
    """Advance one trajectory to ``cfg[C_T_END]``; resumable.

    Parameters
    ----------
    mdl : KernelModel
    cfg, icfg : ndarray
        Float and int settings, indexed by the ``C_*`` and ``I_*`` constants.
    sv : KernelState
        Updated in place; a later call continues from it.
    wk : KernelWork
        Scratch space.
    out : KernelOutput
        Spike, event and record buffers, filled in place.

    Returns
    -------
    int
        ``STATUS_DONE``, ``STATUS_BUFFER_FULL`` (grow ``out`` and call again),
        ``STATUS_ZENO`` (neuron ``2 i + l`` in ``sv.ist[J_FAIL]``),
        ``STATUS_NONFINITE`` or ``STATUS_STEP_UNDERFLOW`` (time in ``sv.st[S_T]``).
    """
    spiking = icfg[I_SPIKING] == 1
    n_p = icfg[I_NP]
    n = sv.s.shape[0]
    n_y = mdl.C_y.shape[0]
    t_final = cfg[C_T_END]
    rtol = cfg[C_RTOL]
    atol = cfg[C_ATOL]
    h_max = cfg[C_HMAX]
    merge_tol = cfg[C_MERGE_TOL]
    s = sv.s
    if sv.ist[J_STARTED] == 0:
        _observe(0.0, _state_norm(s, n_p), cfg, icfg, sv)
        sv.ist[J_GRID] = 1
        while sv.ist[J_EXTRA] < out.extra_t.shape[0] and out.extra_t[sv.ist[J_EXTRA]] <= 0.0:
            sv.ist[J_EXTRA] += 1
        while sv.ist[J_REC] < out.rec_t.shape[0] and out.rec_t[sv.ist[J_REC]] <= 0.0:
            for i in range(n_p):
                out.rec_x[sv.ist[J_REC], i] = s[i]
            sv.ist[J_REC] += 1
        sv.ist[J_STARTED] = 1
        sv.ist[J_NEED_F] = 1
        if spiking:  # a potential initialised at its threshold fires at t = 0
            any_fire = False
            for c in range(n_y):
                wk.t_cross[c] = np.inf
                f0 = sv.xi[c, 0] >= mdl.thr[c, 0]
                f1 = sv.xi[c, 1] >= mdl.thr[c, 1]
                if f0 or f1:
                    any_fire = True
                    wk.t_cross[c] = 0.0
                    wk.l_cross[c] = 2 if (f0 and f1) else (0 if f0 else 1)
            if any_fire:
                status = _fire(0.0, 0.0, 0.0, cfg, icfg, mdl, sv, wk, out)
                if status != STATUS_DONE:
                    return status
    t = sv.st[S_T]
    while t < t_final:
        if spiking and _buffers_full(icfg, sv, out):
            return STATUS_BUFFER_FULL
        if sv.ist[J_NEED_F]:
            _rhs(t, s, sv.f, mdl, wk)
            sv.ist[J_NEED_F] = 0
        if sv.st[S_H] <= 0.0:
            sv.st[S_H] = _initial_step(t, s, sv.f, rtol, atol, min(h_max, t_final - t), mdl, wk)
        h = min(sv.st[S_H], h_max)
        last = False
        if t + h >= t_final or t_final - (t + h) <= 1e-12 * max(1.0, t_final):
            h = t_final - t
            last = True
        rejected = False
        while True:
            err = _rk_step(t, s, sv.f, h, rtol, atol, mdl, wk)
            if err <= 1.0:
                break
            rejected = True
            last = False
            sv.ist[J_REJECTED] += 1
            h *= max(MIN_FACTOR, SAFETY * err ** -0.2) if math.isfinite(err) else MIN_FACTOR
            if h <= 8.0 * EPS * max(abs(t), 1e-3):
                sv.st[S_T] = t
                return STATUS_STEP_UNDERFLOW if math.isfinite(err) else STATUS_NONFINITE
        sv.ist[J_STEPS] += 1
        t_new = t_final if last else t + h
        factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err ** -0.2)
        if rejected:
            factor = min(1.0, factor)
        h_next = h * factor
        _dense_matrix(h, wk)
        t_end = t_new
        fired = False
        t_best = np.inf
        if spiking:
            _output_quartics(s, h, mdl, wk)
            lim = t_new
            for c in range(n_y):
                upper = min(lim, t_best + merge_tol)
                reached = _scan_channel(c, t, upper, t, h, sv.xi, wk.acc, mdl, wk)
                if wk.t_cross[c] < np.inf:
                    t_best = min(t_best, wk.t_cross[c])
                elif reached < upper:
                    lim = reached
            fired = t_best <= lim
            t_end = t_best if fired else lim
            for c in range(n_y):
                _advance_channel(c, t, t_end, t, h, sv.xi, sv.I, mdl, wk)
        _observe_segment(t, t_end, s, t, h, cfg, icfg, sv, wk, out)
        if t_end == t_new:
            for i in range(n):
                s[i] = wk.s_new[i]
                sv.f[i] = wk.K[6, i]
        else:
            _dense_state(s, h, (t_end - t) / h, wk.s_tmp, n, wk)
            for i in range(n):
                s[i] = wk.s_tmp[i]
            sv.ist[J_NEED_F] = 1
        for i in range(n):
            if not math.isfinite(s[i]):
                sv.st[S_T] = t_end
                return STATUS_NONFINITE
        _observe(t_end, _state_norm(s, n_p), cfg, icfg, sv)
        t = t_end
        sv.st[S_T] = t
        sv.st[S_H] = h_next
        if fired:
            status = _fire(t, t_best, merge_tol, cfg, icfg, mdl, sv, wk, out)
            if status != STATUS_DONE:
                return status
    return STATUS_DONE
