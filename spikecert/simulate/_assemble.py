"""Turn a :class:`~spikecert.model.LoweredLoop` into the arrays of the kernel.

The smooth state is s = (x_p, x_g, x_f, x_c) (THEORY sections 1 and 7, the generic
lowered form of :meth:`~spikecert.model.LoweredLoop.baseline_form`): plant, the
plant-input filter, the controller-input filter, controller.  In the continuous baseline every link feeds its
filter continuously; in spiking mode the filter of each spiking link flows with its own
A only and jumps by B_raw Gamma at that link's spikes, and the encoder watches every
spiking link's signal (the sensor's y = C_p x_p + y0 + w, the plant-input link's
u_c = C_c x_c + D_c y_hat + u0), stacked sensor channels first, so spikes of both
links interleave and crossings of both at one instant are one jump.  The jumps use the
raw decoder inputs and the true amplitudes, while the baseline uses the lowered ones
(encoder gain kappa absorbed).  Exogenous signals are split into sums of
sinusoids (:meth:`~spikecert.expr.Expr.sinusoids`, evaluated in closed form, with
exact antiderivatives for the membrane potentials) and any other formula, compiled by
:meth:`~spikecert.expr.Expr.to_program` and run by the packed interpreter.

A sinusoid a cos(omega t + phase) of the exogenous signals that enters the ODE through
column e of E_ext is split off the state in closed form (:func:`_split_sinusoids`): its
periodic response s_p(t) = Re(X exp(i (omega t + phase))), X = a (i omega I - M)^{-1} e,
solves s_p' = M s_p + e a cos(omega t + phase), so z = s - s_p obeys the same ODE
without that input, with the nonlinearity evaluated at z + s_p, and needs no step that
resolves omega.  The encoder reads C_y s_p as more sinusoids of its noise, every
observation of the state adds s_p, and a jump, which changes s by J Gamma, changes z by
it.  Only a sinusoid with omega > 0 and (i omega I - M) well conditioned
(:data:`SPLIT_MAX_COND`) is split; any other signal stays in E_ext v(t) with its step
limit.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..expr.interpreter import pack_programs, run_packed
from ..model import LoweredLoop
from ._kernels import EncoderModel, FloatArray, IntArray, OdeModel, Programs, Waves

if TYPE_CHECKING:  # pragma: no cover
    from ..expr import Expr

__all__ = ["Assembled", "assemble", "SPLIT_MAX_COND"]

#: A sinusoid of frequency omega is split off in closed form only when the 2-norm
#: condition number of (i omega I - M) is at most this (else it stays in the ODE, with
#: its step limit): the response X = a (i omega I - M)^{-1} e is then accurate to about
#: this times the machine epsilon, relative.
SPLIT_MAX_COND = 1e8


@dataclass(frozen=True)
class Assembled:
    """Kernel arrays of one loop in one mode, and the step limits they imply.

    Attributes
    ----------
    ode, encoder
        The :class:`~spikecert.simulate._kernels.OdeModel` and
        :class:`~spikecert.simulate._kernels.EncoderModel`.
    n_p, n_f, n_c, n_y, n_g
        Dimensions; s = (x_p, x_g, x_f, x_c) has n_p + n_g + n_f + n_c components, and
        n_y is the number of encoded channels (every spiking link's, stacked).
    h_max
        Largest integrator step: ``max_step``, and in the ODE right-hand side every
        sinusoid of frequency f that is not split off resolved by h <= 1/(8 f) and every
        other formula by h <= 2 ``signal_dt``; in spiking mode with a non-sinusoidal
        noise formula also h <= ``piece_capacity / 4`` ``signal_dt`` (so one step's
        pieces fit).
    stack_size
        Interpreter stack length.
    n_split, n_kept
        The exogenous sinusoids of the ODE split off in closed form (the kernel
        integrates z = s - s_p(t)), and those that stay in its right-hand side.
    observe_dt
        The largest spacing of the metric grid that keeps the window max and the
        envelope margin sampled as densely as the steps the split removed: 1/(8 f) for
        each split sinusoid whose amplitude in x_p exceeds ``atol`` (inf for none).
    """

    ode: OdeModel
    encoder: EncoderModel
    n_p: int
    n_f: int
    n_c: int
    n_y: int
    h_max: float
    stack_size: int
    n_g: int = 0
    n_split: int = 0
    n_kept: int = 0
    observe_dt: float = math.inf

    @property
    def n(self) -> int:
        """The size of s = (x_p, x_g, x_f, x_c)."""
        return self.n_p + self.n_g + self.n_f + self.n_c

    def particular(self, t: np.ndarray | float) -> np.ndarray:
        """The split-off periodic response s_p(t), shape t.shape + (n,) (zeros when no
        sinusoid is split off): the state is s(t) = z(t) + s_p(t)."""
        t = np.asarray(t, float)
        sp = self.ode.sp
        out = np.zeros(t.shape + (self.n,))
        for i in range(self.n):
            for q in range(sp.ptr[i], sp.ptr[i + 1]):
                out[..., i] += sp.a[q] * np.cos(sp.w[q] * t + sp.ph[q])
        return out


class _SignalTable(NamedTuple):
    """The kernel's form of a list of t-expressions (see :func:`_signal_table`)."""

    ptr: IntArray
    amplitude: FloatArray
    omega: FloatArray
    phase: FloatArray
    gen: IntArray
    leaf: FloatArray
    h_limit: float


def _signal_table(exprs: Iterable[Expr | None], programs: list[tuple[np.ndarray, np.ndarray]],
                  signal_dt: float) -> _SignalTable:
    """CSR sinusoid table and program indices of a list of t-expressions (None = 0).

    Returns ``(ptr, amplitude, omega, phase, gen, leaf, h_limit)`` where ``leaf`` is
    the per-channel longest unsplit piece for root isolation and ``h_limit`` the step
    that resolves every channel when the signal enters the ODE right-hand side.
    """
    ptr, gen = [0], []
    amp: list[float] = []
    omega: list[float] = []
    phase: list[float] = []
    leaf: list[float] = []
    h_limit = math.inf
    for expr in exprs:
        waves = None if expr is None else expr.sinusoids("t")
        if expr is not None and waves is None:
            gen.append(len(programs))
            programs.append(expr.to_program({"t": 0}))
            leaf.append(signal_dt)
            h_limit = min(h_limit, 2.0 * signal_dt)
        else:
            gen.append(-1)
            f_max = 0.0
            for a, w, p in waves or ():
                amp.append(a)
                omega.append(w)
                phase.append(p)
                f_max = max(f_max, w / (2.0 * math.pi))
            leaf.append(1.0 / (32.0 * f_max) if f_max > 0 else math.inf)
            if f_max > 0:
                h_limit = min(h_limit, 1.0 / (8.0 * f_max))
        ptr.append(len(amp))
    return _SignalTable(np.array(ptr, np.int64), np.array(amp, float), np.array(omega, float),
                        np.array(phase, float), np.array(gen, np.int64), np.array(leaf, float), h_limit)


class _Split(NamedTuple):
    """The exogenous sinusoids split off the ODE (:func:`_split_sinusoids`): the ODE's
    table without them, and each split one as (omega, phase, X) with s_p its
    Re(X exp(i (omega t + phase)))."""

    kept: _SignalTable
    waves: list[tuple[float, float, np.ndarray]]


def _split_sinusoids(M: FloatArray, E_ext: FloatArray, table: _SignalTable, signal_dt: float) -> _Split:
    """Split every sinusoid of the ODE's exogenous signals that has a closed-form periodic
    response off the table: omega > 0 and cond(i omega I - M) <= :data:`SPLIT_MAX_COND`.

    The kept table has the same channels (the programs of non-sinusoidal formulas stay)
    and the step limit of what is left in it (1/(8 f) per kept sinusoid, 2 ``signal_dt``
    per program)."""
    n = M.shape[0]
    ptr, amp, omega, phase = [0], [], [], []
    waves: list[tuple[float, float, np.ndarray]] = []
    h_limit = math.inf
    for k in range(len(table.gen)):
        if table.gen[k] >= 0:
            h_limit = min(h_limit, 2.0 * signal_dt)
        for q in range(table.ptr[k], table.ptr[k + 1]):
            a, w, p = float(table.amplitude[q]), float(table.omega[q]), float(table.phase[q])
            if w > 0.0:
                shifted = 1j * w * np.eye(n) - M
                if np.linalg.cond(shifted) <= SPLIT_MAX_COND:
                    waves.append((w, p, a * np.linalg.solve(shifted, E_ext[:, k].astype(complex))))
                    continue
            amp.append(a)
            omega.append(w)
            phase.append(p)
            f = w / (2.0 * math.pi)
            if f > 0:
                h_limit = min(h_limit, 1.0 / (8.0 * f))
        ptr.append(len(amp))
    kept = table._replace(ptr=np.array(ptr, np.int64), amplitude=np.array(amp, float),
                          omega=np.array(omega, float), phase=np.array(phase, float), h_limit=h_limit)
    return _Split(kept, waves)


def _response_table(rows: FloatArray, waves: list[tuple[float, float, np.ndarray]]) -> Waves:
    """The sinusoid table of rows @ s_p(t), one channel per
    row: each split wave contributes |r X| cos(omega t + phase + arg(r X)) (none where
    r X = 0)."""
    ptr, amp, omega, phase = [0], [], [], []
    for r in rows:
        for w, p, X in waves:
            c = complex(r @ X)
            if c != 0:
                amp.append(abs(c))
                omega.append(w)
                phase.append(p + math.atan2(c.imag, c.real))
        ptr.append(len(amp))
    return Waves(np.array(ptr, np.int64), np.array(amp, float), np.array(omega, float), np.array(phase, float))


def _with_waves(table: _SignalTable, extra: Waves) -> _SignalTable:
    """A signal table with the sinusoids of ``extra`` (same channels) appended to each channel."""
    e_ptr, e_a, e_w, e_ph = extra
    ptr, amp, omega, phase = [0], [], [], []
    for c in range(len(table.gen)):
        for src_ptr, a, w, ph in ((table.ptr, table.amplitude, table.omega, table.phase), (e_ptr, e_a, e_w, e_ph)):
            for q in range(src_ptr[c], src_ptr[c + 1]):
                amp.append(a[q])
                omega.append(w[q])
                phase.append(ph[q])
        ptr.append(len(amp))
    leaf = table.leaf.copy()
    for c in range(len(table.gen)):
        f_max = max((w / (2.0 * math.pi) for w in omega[ptr[c]:ptr[c + 1]]), default=0.0)
        if f_max > 0:
            leaf[c] = min(leaf[c], 1.0 / (32.0 * f_max))
    return table._replace(ptr=np.array(ptr, np.int64), amplitude=np.array(amp, float),
                          omega=np.array(omega, float), phase=np.array(phase, float), leaf=leaf)


def _unresolved_limit(waves: list[tuple[float, float, np.ndarray]], H_nl: FloatArray, E_nl: FloatArray,
                      lipschitz: FloatArray, atol: float) -> float:
    """The largest step at which each split sinusoid's forcing through the nonlinearity
    adds at most ``atol`` to a step, or is resolved.

    The nonlinearity sees the split sinusoid q (frequency f) at amplitude |H_j X_q| in
    row j, so it forces z' by at most F_q = max_i sum_j |E_nl[i, j]| L_j |H_j X_q|; a step
    h that does not resolve it (h > 1/(8 f)) may misrepresent it by up to h F_q, which
    the error estimate need not see.  The limit is max(1/(8 f), atol / F_q) for each
    (no limit where F_q = 0: a linear loop, or a sinusoid that does not reach phi)."""
    limit = math.inf
    gain = np.abs(E_nl) * lipschitz[None, :]  # n x rows
    for w, _, X in waves:
        forcing = float(np.max(gain @ np.abs(H_nl @ X), initial=0.0))
        if forcing > 0:
            limit = min(limit, max(1.0 / (8.0 * (w / (2.0 * math.pi))), atol / forcing))
    return limit


def assemble(lowered: LoweredLoop, *, continuous: bool, max_step: float, signal_dt: float,
             piece_capacity: int, atol: float) -> Assembled:
    """Kernel arrays for the spiking loop (``continuous=False``) or its baseline.

    Parameters
    ----------
    lowered
        ``loop.lower()``.
    continuous
        Feed y to the decoder continuously (THEORY section 1, continuous baseline).
    max_step, signal_dt, piece_capacity, atol
        See :class:`~spikecert.simulate.simulator.SimulationOptions` (``atol`` bounds what
        a split sinusoid's forcing through the nonlinearity may add to a step:
        :func:`_unresolved_limit`).
    """
    loop = lowered.loop
    d = lowered.dims
    n_p, n_f, n_c = d["n_p"], d["n_f"], d["n_c"]
    n = lowered.n
    sl = lowered.slices()
    P, C = sl["p"], sl["c"]
    lw = lowered
    form = lowered.baseline_form()
    M, kvec, B_w = form["M"].copy(), form["k"].copy(), form["B_w"].copy()
    links = lowered.spiking
    if not continuous:  # each spiking link's filter gets spikes instead of its signal
        for lk in links:
            M[lk.block, :] = 0.0
            M[lk.block, lk.block] = lk.filter[0]
            kvec[lk.block] = 0.0
            B_w[lk.block] = 0.0
    n_y = sum(lk.n for lk in links)  # encoded channels (stacked over the spiking links)

    programs: list[tuple[np.ndarray, np.ndarray]] = []
    nl = lowered.nonlinearity
    rows: list[FloatArray] = []
    cols: list[FloatArray] = []
    progs: list[int] = []
    lips: list[float] = []  # the Lipschitz constant of each row's phi
    if nl is not None:
        for j in range(nl.m):
            k = len(programs)
            programs.append(nl.phi[j].to_program({"z": 0}))
            h_row, g_col = np.zeros(n), np.zeros(n)
            h_row[P], g_col[P] = nl.H[j], nl.G[:, j]
            rows.append(h_row)
            cols.append(g_col)
            progs.append(k)
            lips.append(float(nl.lipschitz[j]))
            if lw.G_c is not None and lw.H_c is not None:
                h_row, g_col = np.zeros(n), np.zeros(n)
                h_row[C], g_col[C] = lw.H_c[j], lw.G_c[:, j]
                rows.append(h_row)
                cols.append(g_col)
                progs.append(k)
                lips.append(float(nl.lipschitz[j]))
    H_nl = np.array(rows, float).reshape(len(rows), n)
    E_nl = np.array(cols, float).reshape(len(cols), n).T.copy()

    ext_exprs = list(loop.disturbance.expressions)
    ext_blocks = [form["B_d"]]
    if np.any(B_w):  # noise that reaches the smooth state (always in the baseline)
        ext_exprs += list(loop.noise.expressions)
        ext_blocks.append(B_w)
    E_ext = np.hstack(ext_blocks) if ext_exprs else np.zeros((n, 0))
    split = _split_sinusoids(M, E_ext, _signal_table(ext_exprs, programs, signal_dt), signal_dt)
    ext = split.kept
    enc_noise = [] if continuous else [_combined(loop.noise.expressions, row) for lk in links for row in lk.noise]
    noise = _signal_table(enc_noise, programs, signal_dt)
    if continuous:  # the encoder is unused: empty tables of the right length
        noise = noise._replace(ptr=np.zeros(n_y + 1, np.int64), gen=np.full(n_y, -1, np.int64),
                               leaf=np.full(n_y, math.inf), h_limit=math.inf)

    h_max = min(max_step, ext.h_limit, _unresolved_limit(split.waves, H_nl, E_nl, np.array(lips, float), atol))
    if not continuous and np.any(noise.gen >= 0):
        h_max = min(h_max, piece_capacity / 4 * signal_dt)

    # The encoded signals s = C_y X + y0 + noise, and the spike jumps with the raw
    # decoder inputs: the spikes carry the true amplitudes.
    C_y = np.vstack([lk.rows for lk in links]).reshape(n_y, n)
    if not continuous and split.waves:  # the encoder sees y = C_y (z + s_p) + y0 + w
        noise = _with_waves(noise, _response_table(C_y, split.waves))
    y_const = np.concatenate([lk.constant for lk in links])
    J = np.hstack([lk.raw_entry for lk in links]).reshape(n, n_y)
    enc = lowered.spike_encoder

    code_all, code_off, consts_all, const_off, depth = pack_programs(programs)
    stack = np.zeros(max(depth, 1))
    phi0 = np.array([run_packed(k, code_all, code_off, consts_all, const_off, np.zeros(1), stack)
                     for k in progs], float)
    ode = OdeModel(
        M=M, kvec=kvec, E_nl=E_nl, H_nl=H_nl, phi0=phi0, phi_prog=np.array(progs, np.int64),
        E_ext=np.ascontiguousarray(E_ext, float),
        ext_ptr=ext.ptr, ext_a=ext.amplitude, ext_w=ext.omega, ext_ph=ext.phase, ext_gen=ext.gen,
        code_all=code_all, code_off=code_off, consts_all=consts_all, const_off=const_off,
        sp=_response_table(np.eye(n), split.waves), hp=_response_table(H_nl, split.waves),
    )
    generic_noise = bool(np.any(noise.gen >= 0))
    encoder = EncoderModel(
        C_y=np.ascontiguousarray(C_y, float), y0=np.array(y_const, float),
        w_ptr=noise.ptr, w_a=noise.amplitude, w_w=noise.omega, w_ph=noise.phase, w_gen=noise.gen,
        w_leaf=noise.leaf,
        thr=np.array(enc.thresholds, float), amp=np.array(enc.amplitudes, float),
        J=np.ascontiguousarray(J, float),
        progs=Programs(code_all, code_off, consts_all, const_off, np.zeros(1), stack.copy())
        if generic_noise else None,
        refractory=np.array(getattr(enc, "refractory", np.zeros_like(enc.thresholds)), float),
        leak=np.array(getattr(enc, "leak", np.zeros_like(enc.thresholds)), float),
    )
    return Assembled(ode=ode, encoder=encoder, n_p=n_p, n_f=n_f, n_c=n_c, n_y=n_y, h_max=float(h_max),
                     stack_size=max(depth, 1), n_g=n - n_p - n_f - n_c, n_split=len(split.waves),
                     n_kept=len(ext.amplitude),
                     observe_dt=min((1.0 / (8.0 * (w / (2.0 * math.pi))) for w, _, X in split.waves
                                     if np.max(np.abs(X[:n_p]), initial=0.0) > atol), default=math.inf))


def _combined(exprs: tuple[Expr | None, ...], row: np.ndarray) -> Expr | None:
    """The noise sum_j row_j w_j of one encoded channel as one expression (None = 0);
    a unit row is the channel's own expression, unchanged."""
    from ..expr.nodes import Const, binop

    terms = [(float(c), e) for c, e in zip(row, exprs) if c != 0 and e is not None]
    if not terms:
        return None
    out: Expr | None = None
    for c, e in terms:
        term = e if c == 1.0 else binop("*", Const(c), e)
        out = term if out is None else binop("+", out, term)
    return out
