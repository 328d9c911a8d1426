"""numba kernels of the exact hybrid simulator (THEORY sections 1 and 2).

One kernel, :func:`run_kernel`, advances one trajectory of the closed loop

    s' = M s + k + E_nl (phi(H_nl s) - phi(0)) + E_ext v(t),    s = (x_p, x_f, x_c)

with an adaptive Dormand-Prince 5(4) integrator and Shampine's quartic dense output.
The exogenous sinusoids that have a closed-form periodic response s_p(t) are split off
(:mod:`spikecert.simulate._assemble`): the kernel then advances z = s - s_p(t), whose
ODE has no such input, phi is evaluated at H_nl (z + s_p(t)), the encoder's noise table
carries C_y s_p, and every norm and record adds s_p(t) (``OdeModel.sp``, ``hp``); a
jump changes z and s alike.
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
``STATUS_BUFFER_FULL`` once the caller has grown the spike/event buffers, and after a
``STATUS_YIELD``: a call makes at most ``max_steps`` accepted steps, so that the caller
regains control at a bounded interval (to handle a signal, or to stop when told to).
Every quantity a step reads is in the caller's arrays, so a trajectory run in many calls
is the trajectory run in one, bit for bit.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple, TypeAlias, TypeVar

import numpy as np
from numba import types
from numba.core.datamodel import models, register_default
from numba.extending import overload
from numpy.typing import NDArray

from .._jit import njit
from ..expr.interpreter import run_packed

if TYPE_CHECKING:  # pragma: no cover - numba's Dispatcher is not subscriptable at run time
    from numba.core.dispatcher import Dispatcher

__all__ = [
    "Waves",
    "OdeModel",
    "EncoderModel",
    "Programs",
    "KernelSettings",
    "KernelState",
    "KernelWork",
    "KernelOutput",
    "KernelFunction",
    "EncoderPair",
    "run_kernel",
]

FloatArray: TypeAlias = NDArray[np.float64]
IntArray: TypeAlias = NDArray[np.int64]

# ---------------------------------------------------------------------------------------
# Data layout (named tuples of arrays; the kernel mutates the arrays in place).


class Waves(NamedTuple):
    """Rows of sums of sinusoids: row i is sum_q a[q] cos(w[q] t + ph[q]) over q in
    [ptr[i], ptr[i + 1])."""

    ptr: IntArray
    a: FloatArray
    w: FloatArray
    ph: FloatArray


class OdeModel(NamedTuple):
    """The smooth right-hand side.  A signal table (``*_ptr`` CSR over channels, then
    amplitude, omega, phase) holds every sum of sinusoids; ``*_gen[i] >= 0`` names the
    packed program of a channel that is not one.

    The kernel's state is z = s - s_p(t), where s_p is the closed-form periodic response
    of the linear part to the exogenous sinusoids split off the ODE
    (:func:`spikecert.simulate._assemble.assemble`; s_p = 0 and z = s when none is):
    ``sp`` is the table of s_p(t) per component of s, ``hp`` that of H_nl s_p(t) per
    nonlinearity, so that phi and every observation of the state see z + s_p(t)."""

    M: FloatArray               # linear part and constant term of s'
    kvec: FloatArray
    E_nl: FloatArray            # componentwise nonlinearities phi_j((H_nl s)_j)
    H_nl: FloatArray
    phi0: FloatArray
    phi_prog: IntArray
    E_ext: FloatArray           # input matrix of the exogenous signals v(t)
    ext_ptr: IntArray           # v(t): sinusoid table + programs
    ext_a: FloatArray
    ext_w: FloatArray
    ext_ph: FloatArray
    ext_gen: IntArray
    code_all: IntArray          # packed expression programs
    code_off: IntArray
    consts_all: FloatArray
    const_off: IntArray
    sp: Waves                   # s_p(t), one row per component of s
    hp: Waves                   # H_nl s_p(t), one row per nonlinearity


class Programs(NamedTuple):
    """A packed program bundle with its value slot and stack (see :func:`spikecert.expr.interpreter.run_packed`)."""

    code_all: IntArray
    code_off: IntArray
    consts_all: FloatArray
    const_off: IntArray
    vbuf: FloatArray
    stack: FloatArray


class EncoderModel(NamedTuple):
    """The encoder and the spike jump.  ``w_leaf[i]`` is the longest piece the root
    isolation of channel i may leave unsplit (``inf`` when the channel has no noise).
    ``progs`` is None when every noise channel is a sum of sinusoids: the kernel is then
    compiled without any interpreter call on the encoder side."""

    C_y: FloatArray             # encoder input y = C_y s + y0 + w
    y0: FloatArray
    w_ptr: IntArray             # noise w(t) per channel
    w_a: FloatArray
    w_w: FloatArray
    w_ph: FloatArray
    w_gen: IntArray
    w_leaf: FloatArray
    thr: FloatArray             # thresholds, amplitudes (n_y x 2), jump matrix
    amp: FloatArray
    J: FloatArray
    progs: Programs | None      # Programs for non-sinusoidal noise, or None
    refractory: FloatArray      # tau_r per neuron (n_y x 2; zeros for an encoder without; the postpone pair reads it)
    leak: FloatArray            # a per neuron (n_y x 2; zeros for an encoder without): xi' = -a xi + y^+- (THEORY 9.2)


class KernelState(NamedTuple):
    """Resumable state: smooth state (z = s - s_p(t) while the kernel runs; the caller
    adds s_p back, :func:`spikecert.simulate.simulator._run_raw`), membrane potentials (n_y x 2), spike counts,
    int_0^t y_i, the float/int scalars indexed by ``S_*``/``J_*``, and per neuron
    (n_y x 2 x 2) the last spike time and the smallest inter-spike time so far (inf)."""

    s: FloatArray
    xi: FloatArray
    counts: IntArray
    I: FloatArray
    st: FloatArray
    ist: IntArray
    isi: FloatArray


class KernelWork(NamedTuple):
    """Scratch arrays: RK stages (7 x n; row 0 is s'(t) when ``J_NEED_F`` is 0), dense-output
    matrix Q (n x 4), output quartics (n_y x 5), per-channel sign-constant pieces (start,
    end, integral, sign; n_y x P), their count, crossing time and neuron per channel
    (0, 1, or 2 = both), the bisection stack, Gamma, the running piece integrals of a
    channel scan; a pair's own per-neuron state kept across the steps and calls of one
    trajectory (``held``: the end of each neuron's refractory window; ``clamped``: 1.0
    where a neuron's potential is held, which :func:`_advance_channel` then leaves as it
    is) and its scratch potentials (``xi_scan``)."""

    K: FloatArray
    s_new: FloatArray
    s_tmp: FloatArray
    ext_buf: FloatArray
    vbuf: FloatArray
    stack: FloatArray
    Q: FloatArray
    cy: FloatArray
    pa: FloatArray
    pb: FloatArray
    pj: FloatArray
    ps: IntArray
    npc: IntArray
    t_cross: FloatArray
    l_cross: IntArray
    dfs: FloatArray
    gamma: FloatArray
    acc: FloatArray
    held: FloatArray            # per neuron (n_y x 2) the end of its refractory window (-inf: none), a pair's own
    xi_scan: FloatArray         # the potentials a pair's scan hands integrate-and-fire's (n_y x 2)
    clamped: FloatArray         # per neuron (n_y x 2) 1.0 while its potential is held (clamp pair), else 0.0


class KernelOutput(NamedTuple):
    """Spike times (n_y x 2 x capacity), optional jump records (time, int y, xi after the
    jump, and the smooth state s just before and just after it: ``ev_x[e, 0]``,
    ``ev_x[e, 1]``), the metric grid spacing (1-array), decimated record times and
    states (the first ``rec_x.shape[1]`` components of s: x_p, or all of s), extra
    metric instants (the window ends), and the further terms of the envelope family
    (k x 3 rows c_k, sigma_k, b_k; k = 0 for a one-term envelope, whose primary term is
    in the settings)."""

    spikes: FloatArray
    ev_t: FloatArray
    ev_I: FloatArray
    ev_xi: FloatArray
    ev_x: FloatArray
    grid_dt: FloatArray
    rec_t: FloatArray
    rec_x: FloatArray
    extra_t: FloatArray
    env_terms: FloatArray


class KernelSettings(NamedTuple):
    """The settings of one trajectory, read-only in the kernel (one typed record).

    numba passes it by value as a struct of scalars: a field read is a register or
    stack load, as cheap as the float/int settings arrays it replaces, and the field
    types are fixed by :meth:`make` (float64, int64, boolean) so that one compiled
    kernel serves every call.
    """

    t_end: float = 0.0          # horizon T
    rtol: float = 0.0           # Dormand-Prince local error tolerances
    atol: float = 0.0
    h_max: float = 0.0          # largest step
    win_lo: float = 0.0         # metric window [win_lo, win_hi]
    win_hi: float = 0.0
    env_c: float = 0.0          # primary envelope term c exp(-sigma t)|X0| + b (used when ``envelope``)
    env_sigma: float = 0.0
    env_x0: float = 0.0
    env_b: float = 0.0
    merge_tol: float = 0.0      # crossings within merge_tol of the earliest fire with it
    max_rate: float = 0.0       # Zeno guard: count <= max_rate t + zeno_burst
    zeno_burst: float = 0.0
    spiking: bool = False       # False: continuous baseline (no encoder)
    envelope: bool = False      # track the envelope margin
    events: bool = False        # record every jump in out.ev_*
    store_spikes: bool = False  # keep the spike times in out.spikes (else counts/ISI only)
    n_p: int = 0                # the first n_p components of s are x_p

    @classmethod
    def make(cls, **values: float) -> KernelSettings:
        """The record with every field coerced to the type of its default (float64,
        boolean or int64 in numba); a field not given keeps its default."""
        unknown = set(values) - set(cls._fields)
        if unknown:
            raise TypeError(f"unknown kernel settings: {sorted(unknown)}")
        return cls(**{name: type(default)(values.get(name, default))
                      for name, default in cls._field_defaults.items()})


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
STATUS_YIELD = 5  # ``max_steps`` accepted steps made in this call: call again to go on

DFS_CAP = 96  # bisection stack of the root isolation (depth <= 94 halvings)

# The integrator's fixed numbers (compile-time constants of the kernels; the tunable
# tolerances are SimulationOptions').  First step (Hairer, Norsett and Wanner, Solving
# ODEs I, II.4): FIRST_STEP_FRACTION |s| / |s'| in the weighted RMS norm, or
# FIRST_STEP_FALLBACK when either norm is below FIRST_STEP_TINY.
FIRST_STEP_FRACTION = 0.01
FIRST_STEP_FALLBACK = 1e-6
FIRST_STEP_TINY = 1e-5
#: A step that would stop within HORIZON_SNAP_REL max(1, T) of the horizon ends on it.
HORIZON_SNAP_REL = 1e-12
#: A positive floor for the stopping tests of root refinement at 0 (not a tolerance).
ROOT_FLOOR = 1e-300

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

# Performance notes.  The kernels never allocate and only borrow arrays that the
# Python caller owns for the whole call, so they are compiled with numba's
# ``_nrt=False`` (no reference counting): otherwise every inlined helper call increfs
# and decrefs each array it touches with atomic operations, which made the encoder
# scan 10-30x slower (the whole cart-pendulum simulation about 2x: CONTRIBUTING.md, "Performance notes").
# ``_nrt`` is private to numba: tests/simulate/test_kernel_flags.py pins what it does and
# pyproject.toml bounds numba's version for it.  The helpers of the step loop are inlined at the numba IR level
# (``inline="always"``), so the split into small functions costs nothing at run time;
# the two scan routines, the metrics of a step and the firing are ordinary compiled
# calls (each runs over a whole step or jump).
_JIT = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)
_INLINE = dict(_JIT, inline="always")

_F = TypeVar("_F", bound=Callable[..., object])


def _jit(fn: _F) -> Dispatcher[_F]:
    """``njit`` with the kernel options: a compiled call of its own."""
    return njit(**_JIT)(fn)


def _inline(fn: _F) -> Dispatcher[_F]:
    """``njit`` with the kernel options, inlined into its callers at the numba IR level."""
    return njit(**_INLINE)(fn)


# ---------------------------------------------------------------------------------------
# The encoder's compiled pair, passed to the kernel as function arguments.
#
# numba compiles a jitted function once per type of each argument, and a jitted function
# passed as an argument has the type ``types.Dispatcher(f)``: the kernel is specialized on
# it and calls it directly, as it calls its own helpers (no function pointer, no cost).
# But numba compares that type by the identity of ``f`` and names it by its address, so a
# ``cache=True`` kernel taking it misses its on-disk cache in every new process and adds
# one more entry each time (numba/numba#6251's fix caches it, it does not find it again).
# :class:`KernelFunction` gives ``f`` a type named and compared by what it is (its module,
# name and bytecode), which is the same in every process: the cached specialization is
# found again, and a changed pair (other bytecode) compiles anew.


class _KernelFunctionType(types.Dispatcher):
    """``types.Dispatcher`` keyed by a name stable across processes (see above)."""

    def __init__(self, dispatcher: Dispatcher, name: str) -> None:
        self._store_object(dispatcher)  # type: ignore[attr-defined]
        super(types.Dispatcher, self).__init__(name)  # skip the address in Dispatcher's name

    @property
    def key(self) -> str:  # type: ignore[override]
        return self.name

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and self.key == other.key

    def __hash__(self) -> int:
        return hash(self.key)


register_default(_KernelFunctionType)(models.OpaqueModel)  # what types.Dispatcher is in numba


def _bytecode_digest(fn: Callable[..., object]) -> str:
    """A digest of a function's bytecode, constants and names (the same in every process)."""
    code = fn.__code__
    return hashlib.sha256(code.co_code + repr((code.co_consts, code.co_names)).encode()).hexdigest()[:16]


class KernelFunction:
    """A jitted function the kernel takes as an argument (an encoder's scan or fire).

    numba types it as its dispatcher, under a name made of its module, name and a
    digest of its bytecode, so that the kernel's specialization for it is cached on
    disk once and found again by every later process.  The digest covers the
    function's own code only: a helper it calls from another module that changes
    without it is not seen (as numba's cache does not see a changed callee).
    """

    __slots__ = ("dispatcher", "_numba_type_")

    def __init__(self, dispatcher: Dispatcher) -> None:
        py_func = dispatcher.py_func
        self.dispatcher = dispatcher
        self._numba_type_ = _KernelFunctionType(
            dispatcher, f"kernel_function({py_func.__module__}.{py_func.__qualname__}, "
                        f"{_bytecode_digest(py_func)})")

    def __call__(self, *args: Any) -> Any:
        """The function itself, called from Python (as the kernel calls it)."""
        return self.dispatcher(*args)

    def __repr__(self) -> str:
        return f"KernelFunction({self._numba_type_.name})"


class EncoderPair(NamedTuple):
    """The compiled scan/fire pair of an encoder kind (contract item 5 of
    :mod:`spikecert.model.encoders.base`), the kernel's arguments that run the encoder.

    ``scan(c, ta, tb, t0, h, xi, enc, wk) -> float`` scans channel ``c`` over [ta, tb]
    of the step [t0, t0 + h] (the output quartics in ``wk.cy``, the potentials ``xi``
    not changed): it records the earliest threshold crossing in ``wk.t_cross[c]``
    (inf for none) with its neuron in ``wk.l_cross[c]`` (0, 1 or 2 = both) and the
    channel's sign-constant pieces in ``wk.pa``/``pb``/``pj``/``ps``/``npc`` (which
    :func:`_advance_channel` integrates), and returns the end of the scanned part.

    ``fire(t, t_best, merge_tol, cf, enc, sv, wk, out) -> int`` fires, at t, the
    neurons whose crossing ``wk.t_cross`` is within merge_tol of t_best: resets,
    counts, records and the jump s += J Gamma, and returns ``STATUS_DONE`` or
    ``STATUS_ZENO``.  :func:`_scan_channel` and :func:`_fire` are integrate-and-fire's.
    """

    scan: KernelFunction
    fire: KernelFunction

    @classmethod
    def of(cls, scan: Dispatcher, fire: Dispatcher) -> EncoderPair:
        """The pair of two jitted functions (``numba.njit``, ``cache=True`` for a pair
        whose kernel should be cached)."""
        return cls(KernelFunction(scan), KernelFunction(fire))


# ---------------------------------------------------------------------------------------
# The smooth right-hand side and one Dormand-Prince step.

@_inline
def _waves(table: Waves, i: int, t: float) -> float:
    """Row i of a sinusoid table at t (0.0 for an empty row)."""
    v = 0.0
    for q in range(table.ptr[i], table.ptr[i + 1]):
        v += table.a[q] * math.cos(table.w[q] * t + table.ph[q])
    return v


@_inline
def _rhs(ode: OdeModel, te: float, x: FloatArray, wk: KernelWork, row: int) -> None:
    """wk.K[row] = M x + k + E_nl (phi(H_nl (x + s_p(te))) - phi0) + E_ext v(te).

    Uses ``wk.vbuf``, ``wk.stack`` (interpreter) and ``wk.ext_buf`` (v(te)) as scratch.
    """
    Kst = wk.K
    n = x.shape[0]
    M = ode.M
    for i in range(n):
        acc = ode.kvec[i]
        for j in range(n):
            acc += M[i, j] * x[j]
        Kst[row, i] = acc
    H_nl = ode.H_nl
    E_nl = ode.E_nl
    for j in range(H_nl.shape[0]):
        z = 0.0
        for q in range(n):
            z += H_nl[j, q] * x[q]
        wk.vbuf[0] = z + _waves(ode.hp, j, te)
        val = run_packed(ode.phi_prog[j], ode.code_all, ode.code_off, ode.consts_all, ode.const_off,
                         wk.vbuf, wk.stack) - ode.phi0[j]
        for i in range(n):
            Kst[row, i] += E_nl[i, j] * val
    E_ext = ode.E_ext
    n_ext = E_ext.shape[1]
    if n_ext:
        ext_buf = wk.ext_buf
        for k in range(n_ext):
            v = 0.0
            for q in range(ode.ext_ptr[k], ode.ext_ptr[k + 1]):
                v += ode.ext_a[q] * math.cos(ode.ext_w[q] * te + ode.ext_ph[q])
            if ode.ext_gen[k] >= 0:
                wk.vbuf[0] = te
                v += run_packed(ode.ext_gen[k], ode.code_all, ode.code_off, ode.consts_all, ode.const_off,
                                wk.vbuf, wk.stack)
            ext_buf[k] = v
        for i in range(n):
            acc = 0.0
            for k in range(n_ext):
                acc += E_ext[i, k] * ext_buf[k]
            Kst[row, i] += acc


@_inline
def _initial_step(s: FloatArray, f0: FloatArray, rtol: float, atol: float, h_max: float) -> float:
    """First step guess (Hairer, Norsett and Wanner, Solving ODEs I, II.4) from s and
    f0 = s'(t) (see FIRST_STEP_FRACTION), at most h_max."""
    n = s.shape[0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        scale = atol + rtol * abs(s[i])
        d0 += (s[i] / scale) ** 2
        d1 += (f0[i] / scale) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h = FIRST_STEP_FALLBACK if (d0 < FIRST_STEP_TINY or d1 < FIRST_STEP_TINY) else FIRST_STEP_FRACTION * d0 / d1
    return min(h, h_max)


@_inline
def _dp_step(ode: OdeModel, t: float, h: float, t_h: float, s: FloatArray, rtol: float, atol: float,
             wk: KernelWork) -> float:
    """One Dormand-Prince 5(4) step of size h from (t, s); returns its error norm.

    Requires ``wk.K[0] = s'(t)``.  Fills the stages ``wk.K[1:7]`` and the 5th-order
    solution ``wk.s_new`` = s(t + h), with ``wk.K[6]`` = s'(t_h, s_new) (first same as
    last; ``t_h`` is t + h, or the horizon itself on the last step).  Returns the RMS
    of h (e . K) / (atol + rtol max(|s|, |s_new|)) over the components (<= 1: accept;
    inf or nan when the stages are not finite).  ``wk.s_tmp`` is scratch (it ends
    equal to s_new).  Allocates nothing, never raises.

    The right-hand side is inlined once, in the stage loop: a second copy for the last
    stage made the integrator-bound baseline 10-13 % slower.
    """
    Kst = wk.K
    s_tmp = wk.s_tmp
    s_new = wk.s_new
    n = s.shape[0]
    for stage in range(1, 7):  # one inlined copy of the right-hand side for all stages
        if stage < 6:
            te = t + DP_C[stage] * h
            for i in range(n):
                acc = 0.0
                for j in range(stage):
                    acc += DP_A[stage, j] * Kst[j, i]
                s_tmp[i] = s[i] + h * acc
        else:
            te = t_h
            for i in range(n):
                acc = 0.0
                for j in range(6):
                    acc += DP_B[j] * Kst[j, i]
                s_new[i] = s[i] + h * acc
                s_tmp[i] = s_new[i]
        _rhs(ode, te, s_tmp, wk, stage)
    err = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(7):
            acc += DP_E[j] * Kst[j, i]
        e = h * acc / (atol + rtol * max(abs(s[i]), abs(s_new[i])))
        err += e * e
    return math.sqrt(err / n)


@_inline
def _shrink_factor(err: float) -> float:
    """Step factor after a rejected attempt (err > 1): in [MIN_FACTOR, SAFETY)."""
    return max(MIN_FACTOR, SAFETY * err ** -0.2) if math.isfinite(err) else MIN_FACTOR


@_inline
def _grow_factor(err: float, rejected: bool) -> float:
    """Factor of the next step after an accepted one (err <= 1): at most MAX_FACTOR,
    and at most 1 when this step needed a rejection first."""
    factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err ** -0.2)
    if rejected:
        factor = min(1.0, factor)
    return factor


@_inline
def _clip_to_horizon(t: float, h: float, t_final: float) -> tuple[float, bool]:
    """(h, last): the step ends on the horizon when it would reach it or stop within
    HORIZON_SNAP_REL max(1, T) of it."""
    if t + h >= t_final or t_final - (t + h) <= HORIZON_SNAP_REL * max(1.0, t_final):
        return t_final - t, True
    return h, False


@_inline
def _accepted_step(ode: OdeModel, t: float, h: float, t_final: float, s: FloatArray, rtol: float, atol: float,
                   ist: IntArray, wk: KernelWork) -> tuple[int, float, float, bool, bool]:
    """Attempt steps from (t, s) with wk.K[0] = s'(t), shrinking h until one is
    accepted.

    Returns ``(status, h, err, last, rejected)``: ``STATUS_DONE`` and the accepted h
    (its stages in wk.K, its solution in wk.s_new), its error norm, whether it ends on
    the horizon and whether an attempt was rejected first; or ``STATUS_STEP_UNDERFLOW``
    / ``STATUS_NONFINITE`` when h fell below 8 eps max(|t|, 1e-3).  Counts rejections
    in ``ist[J_REJECTED]``.
    """
    rejected = False
    while True:
        h, last = _clip_to_horizon(t, h, t_final)
        err = _dp_step(ode, t, h, t_final if last else t + h, s, rtol, atol, wk)
        if err <= 1.0:
            return STATUS_DONE, h, err, last, rejected
        rejected = True
        ist[J_REJECTED] += 1
        h *= _shrink_factor(err)
        if h <= 8.0 * EPS * max(abs(t), 1e-3):
            return (STATUS_STEP_UNDERFLOW if math.isfinite(err) else STATUS_NONFINITE), h, err, False, True


@_inline
def _dense_matrix(Kst: FloatArray, Q: FloatArray) -> None:
    """Shampine's dense-output matrix Q = K' P (n x 4) of the accepted step."""
    for i in range(Q.shape[0]):
        for k in range(4):
            acc = 0.0
            for j in range(7):
                acc += Kst[j, i] * DP_P[j, k]
            Q[i, k] = acc


# ---------------------------------------------------------------------------------------
# Dense output.

@_inline
def _dense_state(s_old: FloatArray, Q: FloatArray, h: float, theta: float, out: FloatArray, m: int) -> None:
    """First m components of s(t0 + theta h) = s_old + h sum_k Q[:, k] theta^(k+1)."""
    for i in range(m):
        out[i] = s_old[i] + h * theta * (Q[i, 0] + theta * (Q[i, 1] + theta * (Q[i, 2] + theta * Q[i, 3])))


@_inline
def _dense_norm(s_old: FloatArray, Q: FloatArray, h: float, theta: float, m: int) -> float:
    """Euclidean norm of the first m components of the dense output at theta."""
    acc = 0.0
    for i in range(m):
        v = s_old[i] + h * theta * (Q[i, 0] + theta * (Q[i, 1] + theta * (Q[i, 2] + theta * Q[i, 3])))
        acc += v * v
    return math.sqrt(acc)


@_inline
def _state_norm(s: FloatArray, m: int) -> float:
    acc = 0.0
    for i in range(m):
        acc += s[i] * s[i]
    return math.sqrt(acc)


@_inline
def _exact_dense_norm(sp: Waves, t: float, s_old: FloatArray, Q: FloatArray, h: float, theta: float,
                      m: int) -> float:
    """Norm of the first m components of s(t) = z(t) + s_p(t), z(t) the dense output at
    theta; :func:`_dense_norm`, bit for bit, when no response is split off."""
    if sp.ptr[m] == 0:
        return _dense_norm(s_old, Q, h, theta, m)
    acc = 0.0
    for i in range(m):
        v = s_old[i] + h * theta * (Q[i, 0] + theta * (Q[i, 1] + theta * (Q[i, 2] + theta * Q[i, 3])))
        v += _waves(sp, i, t)
        acc += v * v
    return math.sqrt(acc)


@_inline
def _exact_state_norm(sp: Waves, t: float, z: FloatArray, m: int) -> float:
    """Norm of the first m components of s(t) = z + s_p(t) (:func:`_state_norm` when no
    response is split off)."""
    if sp.ptr[m] == 0:
        return _state_norm(z, m)
    acc = 0.0
    for i in range(m):
        v = z[i] + _waves(sp, i, t)
        acc += v * v
    return math.sqrt(acc)


# ---------------------------------------------------------------------------------------
# Encoder outputs over one step: y_i(t) = quartic(theta) + w_i(t), theta = (t - t0)/h.

def _generic_noise(progs: Programs | None, k: int, t: float) -> float:  # pragma: no cover - typed by the overload below
    raise NotImplementedError


# Unannotated on purpose: numba requires the typing function and the implementations it
# returns to have identical signatures, annotations included (mypy still checks the body).
@overload(_generic_noise, jit_options=dict(nogil=True, error_model="numpy"), inline="always")
def _generic_noise_impl(progs, k, t):
    """Program k at t; compiled to the constant 0.0 when there are no programs."""
    if isinstance(progs, types.NoneType):
        return lambda progs, k, t: 0.0

    def impl(progs, k, t):
        progs.vbuf[0] = t
        return run_packed(k, progs.code_all, progs.code_off, progs.consts_all, progs.const_off,
                          progs.vbuf, progs.stack)

    return impl


@_inline
def _y(c: int, t: float, t0: float, h: float, enc: EncoderModel, cy: FloatArray) -> float:
    """y_c(t) inside the current step."""
    th = (t - t0) / h
    v = (((cy[c, 4] * th + cy[c, 3]) * th + cy[c, 2]) * th + cy[c, 1]) * th + cy[c, 0]
    for k in range(enc.w_ptr[c], enc.w_ptr[c + 1]):
        v += enc.w_a[k] * math.cos(enc.w_w[k] * t + enc.w_ph[k])
    if enc.w_gen[c] >= 0:
        v += _generic_noise(enc.progs, enc.w_gen[c], t)
    return v


@_inline
def _y_integral(c: int, a: float, b: float, t0: float, h: float, enc: EncoderModel, cy: FloatArray) -> float:
    """int_a^b y_c: exact for a sum of sinusoids, 8-point Gauss-Legendre otherwise."""
    if enc.w_gen[c] >= 0:
        width = b - a
        acc = 0.0
        for k in range(8):
            acc += GL_W[k] * _y(c, a + GL_X[k] * width, t0, h, enc, cy)
        return acc * width
    ta = (a - t0) / h
    tb = (b - t0) / h
    p0, p1, p2, p3, p4 = cy[c, 0], cy[c, 1] / 2, cy[c, 2] / 3, cy[c, 3] / 4, cy[c, 4] / 5
    pa = ta * (p0 + ta * (p1 + ta * (p2 + ta * (p3 + ta * p4))))
    pb = tb * (p0 + tb * (p1 + tb * (p2 + tb * (p3 + tb * p4))))
    acc = h * (pb - pa)
    for k in range(enc.w_ptr[c], enc.w_ptr[c + 1]):
        om = enc.w_w[k]
        if om == 0.0:
            acc += enc.w_a[k] * math.cos(enc.w_ph[k]) * (b - a)
        else:  # sin(om b + ph) - sin(om a + ph), in the cancellation-free product form
            acc += (2.0 * enc.w_a[k] / om) * math.cos(0.5 * om * (a + b) + enc.w_ph[k]) \
                * math.sin(0.5 * om * (b - a))
    return acc


@_inline
def _y_variation(c: int, m: float, r: float, t0: float, h: float, enc: EncoderModel, cy: FloatArray) -> float:
    """Upper bound of |y_c(t) - y_c(m)| for |t - m| <= r (inf for a generic formula).

    Quartic: sum_j |p^(j)(theta_m)/j!| rho^j (Taylor at the midpoint, exact bound);
    sinusoid a cos(omega t + phase): |a| min(2, omega r).
    """
    if enc.w_gen[c] >= 0:
        return np.inf
    th = (m - t0) / h
    rho = r / h
    c1, c2, c3, c4 = cy[c, 1], cy[c, 2], cy[c, 3], cy[c, 4]
    d3 = c3 + 4.0 * c4 * th
    d2 = c2 + th * (3.0 * c3 + 6.0 * c4 * th)
    d1 = c1 + th * (2.0 * c2 + th * (3.0 * c3 + 4.0 * c4 * th))
    bound = rho * (abs(d1) + rho * (abs(d2) + rho * (abs(d3) + rho * abs(c4))))
    for k in range(enc.w_ptr[c], enc.w_ptr[c + 1]):
        bound += abs(enc.w_a[k]) * min(2.0, enc.w_w[k] * r)
    return bound


@_inline
def _root(c: int, a: float, b: float, fa: float, fb: float, t0: float, h: float, enc: EncoderModel,
          cy: FloatArray) -> float:
    """The sign change of y_c in [a, b] (fa fb < 0), Illinois regula falsi."""
    side = 0
    x = 0.5 * (a + b)
    for _ in range(200):
        x = (a * fb - b * fa) / (fb - fa)
        if not (a < x < b):
            x = 0.5 * (a + b)
        fx = _y(c, x, t0, h, enc, cy)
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
        if b - a <= 4.0 * EPS * max(abs(a), abs(b)) + ROOT_FLOOR:
            break
    return x


@_inline
def _locate_crossing(c: int, pa: float, pb: float, sg: int, R: float, J: float, t0: float, h: float,
                     enc: EncoderModel, cy: FloatArray) -> float:
    """The tau in [pa, pb] with sg int_pa^tau y_c = R (0 < R <= J = sg int_pa^pb y_c).

    The left side is nondecreasing with derivative sg y_c >= 0 on a sign-constant
    piece, so the root is unique: safeguarded Newton, bisection fallback.
    """
    lo = pa
    hi = pb
    tau = min(max(pa + (pb - pa) * (R / J), lo), hi)
    for _ in range(100):
        g = sg * _y_integral(c, pa, tau, t0, h, enc, cy) - R
        if g == 0.0:
            return tau
        if g < 0.0:
            lo = tau
        else:
            hi = tau
        d = sg * _y(c, tau, t0, h, enc, cy)
        nxt = tau - g / d if d > 0.0 else 0.5 * (lo + hi)
        if not (lo <= nxt <= hi):
            nxt = 0.5 * (lo + hi)
        if abs(nxt - tau) <= 2.0 * EPS * abs(tau) + ROOT_FLOOR or hi - lo <= 2.0 * EPS * abs(hi) + ROOT_FLOOR:
            return nxt
        tau = nxt
    return hi


@_inline
def _add_piece(c: int, a: float, b: float, sg: int, t0: float, h: float, xi: FloatArray, enc: EncoderModel,
               wk: KernelWork) -> bool:
    """Store a sign-constant piece of channel c; return True when a neuron crosses in it.

    ``wk.acc[l]`` accumulates the integrals of the earlier pieces for neuron l.
    """
    n = wk.npc[c]
    J = 0.0 if sg == 0 else sg * _y_integral(c, a, b, t0, h, enc, wk.cy)
    wk.pa[c, n] = a
    wk.pb[c, n] = b
    wk.pj[c, n] = J
    wk.ps[c, n] = sg
    wk.npc[c] = n + 1
    if sg == 0:
        return False
    lo = 0 if sg > 0 else 1
    R = enc.thr[c, lo] - xi[c, lo] - wk.acc[lo]
    if J >= R:
        wk.t_cross[c] = _locate_crossing(c, a, b, sg, R, J, t0, h, enc, wk.cy)
        wk.l_cross[c] = lo
        return True
    wk.acc[lo] += J
    return False


@_inline
def _sign(x: float) -> int:
    return 1 if x > 0.0 else (-1 if x < 0.0 else 0)


@_jit
def _scan_channel(c: int, ta: float, tb: float, t0: float, h: float, xi: FloatArray, enc: EncoderModel,
                  wk: KernelWork) -> float:
    """Split [ta, tb] into sign-constant pieces of y_c, left to right, until the first
    threshold crossing of either neuron of channel c.

    An interval is one piece when |y_c(mid)| exceeds the variation bound; otherwise
    it is halved down to the leaf width, where an end-point sign change is located.

    Returns the end of the scanned part: the crossing time (also in ``wk.t_cross[c]``),
    tb, or an earlier time when the piece buffer is full.
    """
    cy = wk.cy
    cap = wk.pa.shape[1]
    wk.npc[c] = 0
    wk.t_cross[c] = np.inf
    wk.acc[0] = 0.0
    wk.acc[1] = 0.0
    leaf = enc.w_leaf[c] if enc.w_gen[c] >= 0 else min(enc.w_leaf[c], h / 64.0)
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
        ym = _y(c, m, t0, h, enc, cy)
        # the interval's sign-constant pieces: [a, r) with sign s1 and, when r < b, [r, b) with s2
        r = b
        s2 = 0
        pieces = 1
        if abs(ym) > _y_variation(c, m, 0.5 * (b - a), t0, h, enc, cy):
            s1 = _sign(ym)
        elif b - a > leaf and sp + 2 <= DFS_CAP and a < m < b:
            wk.dfs[sp, 0] = m
            wk.dfs[sp, 1] = b
            wk.dfs[sp + 1, 0] = a
            wk.dfs[sp + 1, 1] = m
            sp += 2
            continue
        else:
            ya = _y(c, a, t0, h, enc, cy)
            yb = _y(c, b, t0, h, enc, cy)
            if (ya > 0.0 and yb < 0.0) or (ya < 0.0 and yb > 0.0):
                r = _root(c, a, b, ya, yb, t0, h, enc, cy)
                s1 = _sign(ya)
                s2 = _sign(yb)
                pieces = 2
            else:  # no end-point sign change on a leaf: sign of its integral
                s1 = _sign(_y_integral(c, a, b, t0, h, enc, cy))
        # one call site of the inlined _add_piece for both pieces: each inlined copy costs
        # seconds of compile time (four copies took 20 s of the kernel's 40 s cold)
        for k in range(pieces):
            if _add_piece(c, a if k == 0 else r, r if k == 0 else b, s1 if k == 0 else s2, t0, h, xi, enc, wk):
                return wk.t_cross[c]
    return tb


#: The leaky potentials' weighted integrals (:func:`_y_weighted`): Gauss-Legendre on
#: sub-intervals where the leak's exponent and each sinusoid's phase change by at most
#: this much (the 8-point rule's error is then below 1e-13 of the integral).
LEAK_GL_SPAN = 0.5


@_inline
def _y_weighted(c: int, a: float, b: float, T: float, rate: float, t0: float, h: float, enc: EncoderModel,
                cy: FloatArray) -> float:
    """int_a^b exp(-rate (T - u)) y_c(u) du (THEORY 9.2: the leaky potential's input),
    composite 8-point Gauss-Legendre on sub-intervals of at most LEAK_GL_SPAN in rate u and
    in the phase of each sinusoid of channel c; the plain integral at rate 0."""
    if rate == 0.0:
        return _y_integral(c, a, b, t0, h, enc, cy)
    width = b - a
    if width <= 0.0:
        return 0.0
    fast = rate
    for k in range(enc.w_ptr[c], enc.w_ptr[c + 1]):
        fast = max(fast, abs(enc.w_w[k]))
    n_sub = max(1, int(math.ceil(fast * width / LEAK_GL_SPAN)))
    sub = width / n_sub
    acc = 0.0
    for j in range(n_sub):
        lo = a + j * sub
        part = 0.0
        for k in range(8):
            u = lo + GL_X[k] * sub
            part += GL_W[k] * math.exp(-rate * (T - u)) * _y(c, u, t0, h, enc, cy)
        acc += part * sub
    return acc


@_jit  # a compiled call: inlined twice it cost every kernel's compile, and only leaky channels call it
def _leaky_potential(c: int, lo: int, xi_a: float, ta: float, t: float, t0: float, h: float, enc: EncoderModel,
                     wk: KernelWork) -> float:
    """Neuron (c, lo)'s leaky potential at t in [ta, end of the stored pieces] from xi_a at
    ta: xi_a exp(-a (t - ta)) + int_ta^t exp(-a (t - u)) y^+- (u) du over the stored
    sign-constant pieces of its sign (THEORY 9.2)."""
    rate = enc.leak[c, lo]
    v = xi_a * math.exp(-rate * (t - ta))
    want = 1 if lo == 0 else -1
    for p in range(wk.npc[c]):
        pa = wk.pa[c, p]
        if pa >= t:
            break
        if wk.ps[c, p] != want:
            continue
        v += want * _y_weighted(c, pa, min(wk.pb[c, p], t), t, rate, t0, h, enc, wk.cy)
    return v


@_jit
def _advance_channel(c: int, ta: float, t_end: float, t0: float, h: float, xi: FloatArray, I: FloatArray,
                     enc: EncoderModel, wk: KernelWork) -> None:
    """Add the integrals of the stored pieces over [ta, t_end] to xi[c] and I[c]; a leaky
    channel's potentials follow xi' = -a xi + y^+- instead (:func:`_leaky_potential`); a
    neuron whose potential is held (``wk.clamped``, the clamp pair's window) keeps it."""
    cy = wk.cy
    generic = enc.w_gen[c] >= 0
    leaky = enc.leak[c, 0] > 0.0 or enc.leak[c, 1] > 0.0
    for p in range(wk.npc[c]):
        a = wk.pa[c, p]
        if a >= t_end:
            break
        sg = wk.ps[c, p]
        if sg == 0:
            continue
        J = wk.pj[c, p] if wk.pb[c, p] <= t_end else sg * _y_integral(c, a, t_end, t0, h, enc, cy)
        lo = 0 if sg > 0 else 1
        if not leaky and wk.clamped[c, lo] == 0.0:
            xi[c, lo] += J
        if generic:
            I[c] += sg * J
    if not generic:  # the running integral in one piece, independent of the split
        I[c] += _y_integral(c, ta, t_end, t0, h, enc, cy)
    if leaky:
        x0 = _leaky_potential(c, 0, xi[c, 0], ta, t_end, t0, h, enc, wk)
        x1 = _leaky_potential(c, 1, xi[c, 1], ta, t_end, t0, h, enc, wk)
        xi[c, 0] = x0
        xi[c, 1] = x1


@_inline
def _output_quartics(enc: EncoderModel, s: FloatArray, Q: FloatArray, h: float, cy: FloatArray) -> None:
    """cy[c] = coefficients (in theta = (t - t0)/h, ascending) of the quartic
    C_y,c s(t0 + theta h) + y0_c of the dense output (the noise is added by ``_y``)."""
    n = s.shape[0]
    for c in range(enc.C_y.shape[0]):
        acc = enc.y0[c]
        for i in range(n):
            acc += enc.C_y[c, i] * s[i]
        cy[c, 0] = acc
        for k in range(4):
            acc = 0.0
            for i in range(n):
                acc += enc.C_y[c, i] * Q[i, k]
            cy[c, k + 1] = h * acc


@_inline
def _scan_step(scan: KernelFunction, t0: float, t1: float, h: float, merge_tol: float, xi: FloatArray,
               enc: EncoderModel, wk: KernelWork) -> tuple[float, float]:
    """The earliest threshold crossing of all neurons in the step [t0, t1], each channel
    scanned by the encoder's ``scan`` (:class:`EncoderPair`).

    Requires the output quartics in ``wk.cy`` (:func:`_output_quartics`).  Scans the
    channels in order; once a crossing at t_best is known, later channels are scanned
    only up to t_best + merge_tol, so every crossing recorded with
    ``wk.t_cross[c] <= t_best + merge_tol`` (neuron ``wk.l_cross[c]``: 0, 1 or 2 =
    both) is one of the same jump, in time order of the potentials (each monotone).

    Returns ``(t_best, lim)``: the earliest crossing time (inf for none) and the end
    of the scanned part (t1, or earlier when a channel's piece buffer filled).  A
    jump happens in this step iff t_best <= lim; xi is not changed.
    """
    lim = t1
    t_best = np.inf
    for c in range(enc.C_y.shape[0]):
        upper = min(lim, t_best + merge_tol)
        reached = scan(c, t0, upper, t0, h, xi, enc, wk)
        if wk.t_cross[c] < np.inf:
            t_best = min(t_best, wk.t_cross[c])
        elif reached < upper:
            lim = reached
    return t_best, lim


# ---------------------------------------------------------------------------------------
# Metrics, records, spikes.

@_inline
def _envelope_bound(t: float, cf: KernelSettings, terms: FloatArray) -> float:
    """The envelope family at t: min over the primary term c exp(-sigma t)|X0| + b and
    the further terms (rows c_k, sigma_k, b_k of ``terms``; none for one term, and then
    the value is the primary term's, bit for bit)."""
    bound = cf.env_c * math.exp(-cf.env_sigma * t) * cf.env_x0 + cf.env_b
    for k in range(terms.shape[0]):
        other = terms[k, 0] * math.exp(-terms[k, 1] * t) * cf.env_x0 + terms[k, 2]
        if other < bound:
            bound = other
    return bound


@_inline
def _observe(t: float, norm: float, cf: KernelSettings, st: FloatArray, terms: FloatArray) -> None:
    """Window max of |x_p| and envelope margin (:func:`_envelope_bound` - |x_p(t)|)."""
    if cf.win_lo <= t <= cf.win_hi and norm > st[S_WMAX]:
        st[S_WMAX] = norm
    if cf.envelope:
        margin = _envelope_bound(t, cf, terms) - norm
        if margin < st[S_MARGIN]:
            st[S_MARGIN] = margin
            st[S_MARGIN_T] = t


@_jit
def _observe_segment(sp: Waves, ta: float, tb: float, s_old: FloatArray, t0: float, h: float,
                     cf: KernelSettings, sv: KernelState, Q: FloatArray, out: KernelOutput) -> None:
    """Metric grid points, extra instants and record times in (ta, tb] (dense output of
    z, plus the split-off response s_p: the state s itself)."""
    n_p = cf.n_p
    st = sv.st
    dt = out.grid_dt[0]
    k = sv.ist[J_GRID]
    while k * dt <= tb:
        tg = k * dt
        if tg > ta:
            _observe(tg, _exact_dense_norm(sp, tg, s_old, Q, h, (tg - t0) / h, n_p), cf, st, out.env_terms)
        k += 1
    sv.ist[J_GRID] = k
    k = sv.ist[J_EXTRA]
    while k < out.extra_t.shape[0] and out.extra_t[k] <= tb:
        te = out.extra_t[k]
        if te > ta:
            _observe(te, _exact_dense_norm(sp, te, s_old, Q, h, (te - t0) / h, n_p), cf, st, out.env_terms)
        k += 1
    sv.ist[J_EXTRA] = k
    k = sv.ist[J_REC]
    while k < out.rec_t.shape[0] and out.rec_t[k] <= tb:
        theta = (out.rec_t[k] - t0) / h
        for i in range(out.rec_x.shape[1]):
            out.rec_x[k, i] = s_old[i] + h * theta * (
                Q[i, 0] + theta * (Q[i, 1] + theta * (Q[i, 2] + theta * Q[i, 3]))) \
                + _waves(sp, i, out.rec_t[k])
        k += 1
    sv.ist[J_REC] = k


@_jit
def _fire(t: float, t_best: float, merge_tol: float, cf: KernelSettings, enc: EncoderModel, sv: KernelState,
          wk: KernelWork, out: KernelOutput) -> int:
    """Fire the neurons marked in wk.t_cross/l_cross within merge_tol of t_best, at t.

    One jump: resets (xi -= Delta, floored at 0), counts and smallest inter-spike
    times, the spike times when ``cf.store_spikes``, the jump s += J Gamma, the event
    record when ``cf.events`` (with s just before and just after the jump), and the
    Zeno guard.  Returns ``STATUS_ZENO`` (neuron
    ``2 c + l`` in ``sv.ist[J_FAIL]``) when a count exceeds max_rate t + zeno_burst,
    else ``STATUS_DONE``; the jump is applied in both cases.
    """
    n_y = enc.C_y.shape[0]
    status = STATUS_DONE
    for c in range(n_y):
        wk.gamma[c] = 0.0
        if wk.t_cross[c] > t_best + merge_tol:
            continue
        for lo in range(2):
            if wk.l_cross[c] != lo and wk.l_cross[c] != 2:
                continue
            sv.xi[c, lo] = max(sv.xi[c, lo] - enc.thr[c, lo], 0.0)
            k = sv.counts[c, lo]
            if cf.store_spikes:
                out.spikes[c, lo, k] = t
            if k > 0 and t - sv.isi[c, lo, 0] < sv.isi[c, lo, 1]:
                sv.isi[c, lo, 1] = t - sv.isi[c, lo, 0]
            sv.isi[c, lo, 0] = t
            sv.counts[c, lo] = k + 1
            wk.gamma[c] += enc.amp[c, 0] if lo == 0 else -enc.amp[c, 1]
            if k + 1 > cf.max_rate * t + cf.zeno_burst:
                status = STATUS_ZENO
                sv.ist[J_FAIL] = 2 * c + lo
    n = sv.s.shape[0]
    e = sv.ist[J_NEV]
    if cf.events:
        for i in range(n):
            out.ev_x[e, 0, i] = sv.s[i]
    for i in range(n):
        acc = 0.0
        for c in range(n_y):
            acc += enc.J[i, c] * wk.gamma[c]
        sv.s[i] += acc
    sv.ist[J_NEED_F] = 1
    if cf.events:
        for i in range(n):
            out.ev_x[e, 1, i] = sv.s[i]
        out.ev_t[e] = t
        for c in range(n_y):
            out.ev_I[e, c] = sv.I[c]
            out.ev_xi[e, c, 0] = sv.xi[c, 0]
            out.ev_xi[e, c, 1] = sv.xi[c, 1]
        sv.ist[J_NEV] = e + 1
    return status


@_jit
def _buffers_full(cf: KernelSettings, sv: KernelState, out: KernelOutput) -> bool:
    """True when the next jump might not fit in the event or spike-time buffers."""
    if cf.events and sv.ist[J_NEV] >= out.ev_t.shape[0]:
        return True
    if not cf.store_spikes:
        return False
    cap = out.spikes.shape[2]
    for c in range(sv.counts.shape[0]):
        if sv.counts[c, 0] >= cap or sv.counts[c, 1] >= cap:
            return True
    return False


@_jit
def _start(fire: KernelFunction, sp: Waves, cf: KernelSettings, enc: EncoderModel, sv: KernelState,
           wk: KernelWork, out: KernelOutput) -> int:
    """The instant t = 0: metrics, first record, and the firing (by the encoder's ``fire``)
    of every potential initialised at its threshold (both neurons of a channel at once if
    both are)."""
    n_p = cf.n_p
    _observe(0.0, _exact_state_norm(sp, 0.0, sv.s, n_p), cf, sv.st, out.env_terms)
    sv.ist[J_GRID] = 1
    while sv.ist[J_EXTRA] < out.extra_t.shape[0] and out.extra_t[sv.ist[J_EXTRA]] <= 0.0:
        sv.ist[J_EXTRA] += 1
    while sv.ist[J_REC] < out.rec_t.shape[0] and out.rec_t[sv.ist[J_REC]] <= 0.0:
        for i in range(out.rec_x.shape[1]):
            out.rec_x[sv.ist[J_REC], i] = sv.s[i] + _waves(sp, i, 0.0)
        sv.ist[J_REC] += 1
    sv.ist[J_STARTED] = 1
    sv.ist[J_NEED_F] = 1
    if not cf.spiking:
        return STATUS_DONE
    any_fire = False
    for c in range(enc.C_y.shape[0]):
        wk.t_cross[c] = np.inf
        f0 = sv.xi[c, 0] >= enc.thr[c, 0]
        f1 = sv.xi[c, 1] >= enc.thr[c, 1]
        if f0 or f1:
            any_fire = True
            wk.t_cross[c] = 0.0
            wk.l_cross[c] = 2 if (f0 and f1) else (0 if f0 else 1)
    if any_fire:
        return fire(0.0, 0.0, 0.0, cf, enc, sv, wk, out)
    return STATUS_DONE


@_inline
def _move_to(t: float, t_end: float, t_new: float, h: float, s: FloatArray, Q: FloatArray,
             wk: KernelWork) -> tuple[bool, bool]:
    """s := s(t_end) after the accepted step (t, t_new] of size h.

    t_end = t_new: the step's solution wk.s_new, and its FSAL derivative moves to
    wk.K[0]; else (the step was cut at a jump or at the scanned limit) the dense output
    at t_end.  Returns ``(need_f, finite)``: whether s'(t_end) must be evaluated afresh
    (the cut case), and whether every component of s is finite.
    """
    n = s.shape[0]
    need_f = t_end != t_new
    if not need_f:
        for i in range(n):
            s[i] = wk.s_new[i]
            wk.K[0, i] = wk.K[6, i]  # first same as last
    else:
        _dense_state(s, Q, h, (t_end - t) / h, wk.s_tmp, n)
        for i in range(n):
            s[i] = wk.s_tmp[i]
    finite = True
    for i in range(n):
        if not math.isfinite(s[i]):
            finite = False
    return need_f, finite


# ---------------------------------------------------------------------------------------
# The trajectory kernel.

@_jit
def run_kernel(ode: OdeModel, enc: EncoderModel, pair: EncoderPair, cf: KernelSettings, sv: KernelState,
               wk: KernelWork, out: KernelOutput, max_steps: int) -> int:
    """Advance one trajectory to ``cf.t_end``, by at most ``max_steps`` accepted steps; resumable.

    Each pass of the loop: one accepted Dormand-Prince step (:func:`_accepted_step`),
    its dense output (:func:`_dense_matrix`), in spiking mode the crossing scan
    (:func:`_scan_step`) that may cut the step at the earliest crossing and the
    potentials advanced to the cut (:func:`_advance_channel`), the metrics on the
    step (:func:`_observe_segment`), the state moved to the cut (:func:`_move_to`)
    and the jump (the pair's fire; integrate-and-fire's: :func:`_fire`).

    Parameters
    ----------
    ode : OdeModel
    enc : EncoderModel
    pair : EncoderPair
        The encoder kind's compiled scan/fire pair; the kernel is specialized on it
        (compiled, and cached, once per pair).
    cf : KernelSettings
    sv : KernelState
        Updated in place; a later call continues from it.
    wk : KernelWork
        Scratch space (row 0 of ``wk.K`` carries s'(t) between calls).
    out : KernelOutput
        Spike, event and record buffers, filled in place.
    max_steps : int
        Accepted steps this call may make before it returns ``STATUS_YIELD``.

    Returns
    -------
    int
        ``STATUS_DONE``, ``STATUS_BUFFER_FULL`` (grow ``out`` and call again),
        ``STATUS_YIELD`` (``max_steps`` steps made: call again),
        ``STATUS_ZENO`` (neuron ``2 i + l`` in ``sv.ist[J_FAIL]``),
        ``STATUS_NONFINITE`` or ``STATUS_STEP_UNDERFLOW`` (time in ``sv.st[S_T]``).
    """
    if sv.ist[J_STARTED] == 0:
        status = _start(pair.fire, ode.sp, cf, enc, sv, wk, out)
        if status != STATUS_DONE:
            return status
    t_final = cf.t_end
    s = sv.s
    st = sv.st
    ist = sv.ist
    t = st[S_T]
    steps = 0
    while t < t_final:
        if steps >= max_steps:
            return STATUS_YIELD
        if cf.spiking and _buffers_full(cf, sv, out):
            return STATUS_BUFFER_FULL
        if ist[J_NEED_F]:
            _rhs(ode, t, s, wk, 0)
            ist[J_NEED_F] = 0
        h = min(st[S_H], cf.h_max)
        if h <= 0.0:
            h = _initial_step(s, wk.K[0], cf.rtol, cf.atol, cf.h_max)
        status, h, err, last, rejected = _accepted_step(ode, t, h, t_final, s, cf.rtol, cf.atol, ist, wk)
        if status != STATUS_DONE:
            return status
        ist[J_STEPS] += 1
        steps += 1
        t_new = t_final if last else t + h
        h_next = h * _grow_factor(err, rejected)
        _dense_matrix(wk.K, wk.Q)
        t_end = t_new
        fired = False
        t_best = np.inf
        if cf.spiking:
            _output_quartics(enc, s, wk.Q, h, wk.cy)
            t_best, lim = _scan_step(pair.scan, t, t_new, h, cf.merge_tol, sv.xi, enc, wk)
            fired = t_best <= lim
            t_end = t_best if fired else lim
            for c in range(enc.C_y.shape[0]):
                _advance_channel(c, t, t_end, t, h, sv.xi, sv.I, enc, wk)
        _observe_segment(ode.sp, t, t_end, s, t, h, cf, sv, wk.Q, out)
        need_f, finite = _move_to(t, t_end, t_new, h, s, wk.Q, wk)
        if need_f:
            ist[J_NEED_F] = 1
        if not finite:
            st[S_T] = t_end
            return STATUS_NONFINITE
        _observe(t_end, _exact_state_norm(ode.sp, t_end, s, cf.n_p), cf, st, out.env_terms)
        t = t_end
        st[S_T] = t
        st[S_H] = h_next
        if fired:
            status = pair.fire(t, t_best, cf.merge_tol, cf, enc, sv, wk, out)
            if status != STATUS_DONE:
                return status
    return STATUS_DONE


#: Integrate-and-fire's pair (:data:`spikecert.simulate.simulator.KERNEL_ENCODERS` code 0).
IAF_PAIR = EncoderPair.of(_scan_channel, _fire)
