"""Exact hybrid simulation of a spiking closed loop and of its continuous baseline.

The Python layer validates inputs, assembles the kernel arrays once per loop, and runs
initial conditions in parallel threads over the nogil kernel
(:func:`spikecert.simulate._kernels.run_kernel`).  Results are deterministic: each
trajectory is computed by one thread from its own arrays, in the same operations
whatever the number of workers.

References: THEORY section 1 (the loop, the encoder semantics, the baseline), section
2 (the invariant recorded in :class:`~spikecert.simulate.results.SpikeEvents`),
section 6 (the experiment: mean spike rate, window max norm).
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import SimulationError, SpecError
from ..model import ClosedLoop, LoweredLoop
from . import _kernels as K
from ._assemble import Assembled, assemble
from ._leaky import LEAKY_PAIR
from ._refractory import CLAMP_PAIR, POSTPONE_PAIR
from .cases import DEFAULT_MAX_WORK, check_work, estimate_work, short_number
from .results import BatchResult, Envelope, EnvelopeCheck, SpikeEvents, Trajectory

__all__ = ["SimulationOptions", "simulate_batch", "simulate_one", "warmup", "largest_step", "MEMORY_BUDGET_BYTES",
           "KERNEL_ENCODERS"]

#: The compiled scan/fire pair of each encoder kind the kernel runs, by its
#: ``kernel_code`` (:mod:`spikecert.model.encoders`, contract item 5): integrate-and-fire's
#: is code 0, the refractory integrate-and-fire's (postpone, :mod:`._refractory`) code 1.
#: The kernel takes the pair of the loop's encoder as an argument
#: (:class:`~spikecert.simulate._kernels.EncoderPair`), so a new kind simulates by one
#: entry here, ``KERNEL_ENCODERS[code] = EncoderPair.of(scan, fire)``.  An encoder kind
#: whose code is not here certifies but is refused by the simulator, naming its kind.
KERNEL_ENCODERS: dict[int, K.EncoderPair] = {0: K.IAF_PAIR, 1: POSTPONE_PAIR}
KERNEL_ENCODERS[2] = CLAMP_PAIR  # the refractory integrate-and-fire, clamp semantics (THEORY 9.1.4)
KERNEL_ENCODERS[3] = LEAKY_PAIR  # the leaky integrate-and-fire's (THEORY 9.2, :mod:`._leaky`)


@dataclass(frozen=True)
class SimulationOptions:
    """Numerical settings of the simulator.

    Attributes
    ----------
    rtol, atol
        Dormand-Prince 5(4) local error tolerances on s = (x_p, x_f, x_c).
    max_step
        Largest integrator step (s); see :class:`~spikecert.simulate._assemble.Assembled`
        for the limits the signals add.
    grid_dt
        Spacing bound of the dense-output grid on which the window max and the
        envelope margin are evaluated (in addition to step ends and spikes); finer
        where a sinusoid split off the state would have limited the step
        (``Assembled.observe_dt``, :class:`~spikecert.simulate._assemble.Assembled`).
    signal_dt
        Resolution of a noise/disturbance formula that is not a sum of sinusoids
        (sums of sinusoids are handled exactly): longest piece sampled for sign
        changes and integrated by 8-point Gauss-Legendre.
    merge_tol
        Neurons crossing within this time of the earliest crossing fire with it, as
        one jump.
    max_spike_rate, zeno_burst
        Zeno guard: neuron k may have fired at most ``max_spike_rate * t +
        zeno_burst`` times by time t.  :func:`~spikecert.simulate.run_study` and
        ``check --validate`` raise the rate to ``ZENO_GUARD_SAFETY`` times the certified
        maximal rate of the case when that is higher (:func:`~spikecert.simulate.cases.guard_rate`).
    piece_capacity
        Sign-constant pieces stored per channel per step (a step is cut short when
        more would be needed).
    max_work
        A run whose estimated work exceeds this many integrator steps is refused
        before it starts (:func:`~spikecert.simulate.cases.check_work`; ``inf``: no
        limit).  The estimate: the horizon over the loop's largest step per trajectory,
        plus a step per spike at the certified rates where the caller knows them
        (:func:`~spikecert.simulate.run_study`, ``run_case``, falsify).
    """

    rtol: float = 1e-9
    atol: float = 1e-11
    max_step: float = 0.1
    grid_dt: float = 1e-3
    signal_dt: float = 2e-4
    merge_tol: float = 1e-12
    max_spike_rate: float = 1e6
    zeno_burst: float = 10.0
    piece_capacity: int = 2048
    max_work: float = DEFAULT_MAX_WORK

    def __post_init__(self) -> None:
        for name in ("rtol", "atol", "max_step", "grid_dt", "signal_dt", "max_spike_rate"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise SpecError("must be a positive finite number", path=f"simulation.{name}",
                                found=value)
        if not (math.isfinite(self.merge_tol) and self.merge_tol >= 0):
            raise SpecError("must be >= 0", path="simulation.merge_tol", found=self.merge_tol)
        if not (math.isfinite(self.zeno_burst) and self.zeno_burst >= 1):
            raise SpecError("must be >= 1", path="simulation.zeno_burst", found=self.zeno_burst)
        if int(self.piece_capacity) < 16:
            raise SpecError("must be >= 16", path="simulation.piece_capacity", found=self.piece_capacity)
        if not (isinstance(self.max_work, (int, float)) and self.max_work > 0):
            raise SpecError("must be a positive number (inf: no limit)", path="simulation.max_work",
                            found=self.max_work)


_STATUS_TEXT = {
    K.STATUS_NONFINITE: "the state became non-finite",
    K.STATUS_STEP_UNDERFLOW: "the step size underflowed (the loop may be stiff or singular)",
}


def _check_horizon(horizon: float, window: tuple[float, float]) -> tuple[float, tuple[float, float]]:
    try:
        horizon = float(horizon)
        lo, hi = (float(v) for v in window)
    except (TypeError, ValueError):
        raise SpecError("horizon must be a number and window a pair (t0, t1)",
                        path="simulation", found=(horizon, window)) from None
    if not (math.isfinite(horizon) and horizon > 0):
        raise SpecError("must be positive and finite", path="simulation.horizon", found=horizon)
    if not (0 <= lo <= hi <= horizon):
        raise SpecError("is outside the horizon", path="simulation.window", found=(lo, hi),
                        expected=f"0 <= t0 <= t1 <= horizon = {horizon:g}")
    return horizon, (lo, hi)


def _check_state(value: ArrayLike, size: int, name: str) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise SpecError(f"has shape {arr.shape}" if arr.shape != (size,) else "has non-finite entries",
                        path=f"simulation.{name}", expected=f"{size} finite numbers (or one scalar)")
    return arr


def _check_ics(initial_conditions: ArrayLike, n_p: int) -> np.ndarray:
    ics = np.array(initial_conditions, dtype=float)
    if ics.ndim == 1:
        ics = ics[None, :]
    if ics.ndim != 2 or ics.shape[1] != n_p or ics.shape[0] == 0:
        raise SpecError(f"has shape {ics.shape}", path="simulation.initial_conditions",
                        expected=f"n_ic x n_p = (*, {n_p}) with n_ic >= 1")
    if not np.all(np.isfinite(ics)):
        raise SpecError("has non-finite entries", path="simulation.initial_conditions")
    return ics


@dataclass(frozen=True)
class _Setup:
    lowered: LoweredLoop
    asm: Assembled
    settings: K.KernelSettings
    horizon: float
    window: tuple[float, float]
    grid_dt: float
    envelope: Envelope | None
    options: SimulationOptions
    env_terms: np.ndarray  # the envelope's further terms, k x 3 (c, sigma, b); 0 x 3 for one term
    pair: K.EncoderPair  # the encoder's compiled scan/fire pair (KERNEL_ENCODERS)


def _kernel_pair(loop: ClosedLoop, continuous: bool) -> K.EncoderPair:
    """The compiled scan/fire pair of the loop's encoder kind (:data:`KERNEL_ENCODERS`;
    integrate-and-fire's for the continuous baseline, which calls neither).  Refuses an
    encoder kind without one, naming its link; the links of a loop share one kind
    (:attr:`spikecert.model.ClosedLoop.spike_encoder` refuses two)."""
    if continuous:
        return KERNEL_ENCODERS[0]
    for lk in loop.spiking:
        enc = lk.encoder
        if enc is not None and enc.kernel_code not in KERNEL_ENCODERS:
            raise SpecError(f"is of kind {enc.kind!r}, which the simulator has no compiled scan/fire pair for",
                            path=lk.where("encoder"),
                            expected="an encoder kind of spikecert.simulate.simulator.KERNEL_ENCODERS "
                                     "(integrate-and-fire); a certificate of it does not need one")
    return KERNEL_ENCODERS[loop.spike_encoder.kernel_code]


def _setup(loop: ClosedLoop, horizon: float, window: tuple[float, float], continuous: bool,
           envelope: Envelope | tuple[float, float, float] | None, options: SimulationOptions,
           record_events: bool) -> _Setup:
    if not isinstance(loop, ClosedLoop):
        raise SpecError("is not a ClosedLoop", path="loop", found=type(loop).__name__)
    horizon, window = _check_horizon(horizon, window)
    if envelope is not None and not isinstance(envelope, Envelope):
        try:
            c, sigma, b = (float(v) for v in envelope)
            envelope = Envelope(c, sigma, b)
        except (TypeError, ValueError):
            raise SpecError("is not an envelope", path="envelope", found=envelope,
                            expected="(c, sigma, b), finite, with c >= 0 and b >= 0") from None
    lowered = loop.lower()
    pair = _kernel_pair(loop, continuous)
    asm = _assembled(lowered, continuous, options)
    leaky = np.any(asm.encoder.leak > 0, axis=1)
    if not continuous and np.any(leaky & (asm.encoder.w_gen >= 0)):  # the first-root isolation needs sup |y|
        raise SimulationError("a leaky encoder (THEORY 9.2) is simulated only where its channels' noise is zero or "
                              "a sum of sinusoids (the first crossing of a leaky potential is isolated with a bound "
                              "of the input's variation, which a generic formula does not give)")
    env_c, env_sigma, env_b = (0.0, 0.0, 0.0) if envelope is None else envelope.as_tuple()
    settings = K.KernelSettings.make(
        t_end=horizon, rtol=options.rtol, atol=options.atol, h_max=asm.h_max,
        win_lo=window[0], win_hi=window[1], env_c=env_c, env_sigma=env_sigma, env_x0=0.0, env_b=env_b,
        merge_tol=options.merge_tol, max_rate=options.max_spike_rate, zeno_burst=options.zeno_burst,
        spiking=not continuous, envelope=envelope is not None, events=record_events and not continuous,
        store_spikes=True, n_p=asm.n_p)
    # The metric grid: options.grid_dt, and as dense as the steps a split sinusoid no longer limits.
    grid_dt = horizon / math.ceil(horizon / min(options.grid_dt, asm.observe_dt))
    terms = np.zeros((0, 3)) if envelope is None else np.array(envelope.terms, float).reshape(-1, 3)
    return _Setup(lowered=lowered, asm=asm, settings=settings, horizon=horizon, window=window,
                  grid_dt=grid_dt, envelope=envelope, options=options, env_terms=terms, pair=pair)


def _assembled(lowered: LoweredLoop, continuous: bool, options: SimulationOptions) -> Assembled:
    return assemble(lowered, continuous=continuous, max_step=options.max_step, signal_dt=options.signal_dt,
                    piece_capacity=int(options.piece_capacity), atol=options.atol)


def largest_step(loop: ClosedLoop, continuous: bool, options: SimulationOptions) -> float:
    """The largest integrator step of ``loop`` (s): ``options.max_step``, or less where a
    signal needs it (:class:`~spikecert.simulate._assemble.Assembled`); for the work
    estimate of a run (:func:`~spikecert.simulate.cases.estimate_work`)."""
    return _assembled(loop.lower(), continuous, options).h_max


def _check_work(setup: _Setup, n_trajectories: int, case: str | None) -> None:
    """Refuse a batch (or one trajectory) whose steps alone exceed the work limit: the
    horizon over the largest step, for each trajectory (the callers that know the
    certified spike rates check them as well, before)."""
    work = estimate_work(None, horizon=setup.horizon, max_step=setup.asm.h_max, trajectories=n_trajectories)
    check_work(work, setup.options.max_work, (f"{case}: " if case else "")
               + f"horizon {short_number(setup.horizon, 6)} s x {n_trajectories} trajectories")


def _work(asm: Assembled, piece_capacity: int) -> K.KernelWork:
    n = asm.n
    n_y = asm.n_y
    return K.KernelWork(
        K=np.zeros((7, n)), s_new=np.zeros(n), s_tmp=np.zeros(n),
        ext_buf=np.zeros(asm.ode.E_ext.shape[1]), vbuf=np.zeros(1), stack=np.zeros(asm.stack_size),
        Q=np.zeros((n, 4)), cy=np.zeros((n_y, 5)),
        pa=np.zeros((n_y, piece_capacity)), pb=np.zeros((n_y, piece_capacity)),
        pj=np.zeros((n_y, piece_capacity)), ps=np.zeros((n_y, piece_capacity), np.int64),
        npc=np.zeros(n_y, np.int64), t_cross=np.full(n_y, np.inf), l_cross=np.zeros(n_y, np.int64),
        dfs=np.zeros((K.DFS_CAP, 2)), gamma=np.zeros(n_y), acc=np.zeros(2),
        held=np.full((n_y, 2), -np.inf), xi_scan=np.zeros((n_y, 2)), clamped=np.zeros((n_y, 2)),
    )


def _grown(out: K.KernelOutput, spike_cap: int, event_cap: int) -> K.KernelOutput:
    spikes = np.zeros(out.spikes.shape[:2] + (spike_cap,))
    spikes[:, :, : out.spikes.shape[2]] = out.spikes
    n_e = out.ev_t.shape[0]
    ev_t = np.zeros(event_cap)
    ev_t[:n_e] = out.ev_t
    ev_I = np.zeros((event_cap,) + out.ev_I.shape[1:])
    ev_I[:n_e] = out.ev_I
    ev_xi = np.zeros((event_cap,) + out.ev_xi.shape[1:])
    ev_xi[:n_e] = out.ev_xi
    ev_x = np.zeros((event_cap,) + out.ev_x.shape[1:])
    ev_x[:n_e] = out.ev_x
    return out._replace(spikes=spikes, ev_t=ev_t, ev_I=ev_I, ev_xi=ev_xi, ev_x=ev_x)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


#: A kernel call returns to Python after about this much wall time (s; the budget of
#: accepted steps per call adapts to it, :func:`_next_budget`): the interval at which a
#: signal is handled and a worker thread told to stop does so.
YIELD_SECONDS = 0.05
#: The step budget of a trajectory's first kernel call, and the largest.
YIELD_FIRST_STEPS = 64
YIELD_MAX_STEPS = 1 << 20


class _Halted(Exception):
    """A worker thread's trajectory was abandoned: its batch was told to stop."""


def _run_raw(setup: _Setup, x_p0: np.ndarray, x_f0: np.ndarray, x_c0: np.ndarray, n_record: int,
             store_spikes: bool = True, record_state: bool = False, x_g0: np.ndarray | None = None,
             xi0: np.ndarray | None = None, stop: threading.Event | None = None,
             ) -> tuple[int, K.KernelSettings, K.KernelState, K.KernelOutput]:
    """Run the kernel on one initial condition; returns (status, settings, sv, out).
    Without ``store_spikes`` the spike times are not kept (counts and the smallest
    inter-spike time per neuron are, in ``sv``): memory independent of the number of
    spikes.  With ``record_state`` the decimated record holds the whole smooth state
    X, else x_p only.  ``x_g0`` (default: at rest) and ``xi0`` (default: the encoder's)
    complete the initial hybrid state.

    The kernel is called in slices of about :data:`YIELD_SECONDS`
    (``STATUS_YIELD``), which changes nothing in the arithmetic; between two, a
    pending signal is handled (in the main thread: SIGINT's KeyboardInterrupt, the
    CLI's SIGTERM SystemExit) and, once ``stop`` is set, :class:`_Halted` is raised."""
    asm = setup.asm
    x0_norm = 0.0
    if setup.envelope is not None:
        x0_norm = float(np.linalg.norm(setup.lowered.deviation(x_p0, x_f0, x_c0, x_g0)))
    cf = setup.settings._replace(store_spikes=bool(store_spikes), env_x0=x0_norm)
    n_y = asm.n_y
    s0 = setup.lowered.initial_state(x_p0, x_f0, x_c0, x_g0)
    sv = K.KernelState(
        s=s0 - asm.particular(0.0) if asm.n_split else s0.copy(),  # the kernel integrates z = s - s_p(t)
        xi=np.array(setup.lowered.spike_encoder.initial_potential if xi0 is None else xi0, float),
        counts=np.zeros((n_y, 2), np.int64), I=np.zeros(n_y),
        st=np.zeros(K.N_ST), ist=np.zeros(K.N_IST, np.int64), isi=np.zeros((n_y, 2, 2)),
    )
    sv.isi[:, :, 1] = np.inf
    sv.st[K.S_WMAX] = -np.inf  # max over the window instants (the window ends are among them)
    sv.st[K.S_MARGIN] = np.inf
    sv.st[K.S_MARGIN_T] = np.nan
    spike_cap = 256 if cf.spiking and store_spikes else 1
    event_cap = 256 if cf.events else 0
    rec_t = np.linspace(0.0, setup.horizon, n_record)
    out = K.KernelOutput(
        spikes=np.zeros((n_y, 2, spike_cap)), ev_t=np.zeros(event_cap), ev_I=np.zeros((event_cap, n_y)),
        ev_xi=np.zeros((event_cap, n_y, 2)), ev_x=np.zeros((event_cap, 2, asm.n)),
        grid_dt=np.array([setup.grid_dt]), rec_t=rec_t,
        rec_x=np.zeros((n_record, asm.n if record_state else asm.n_p)), extra_t=np.array(sorted(set(setup.window))),
        env_terms=setup.env_terms,
    )
    wk = _work(asm, int(setup.options.piece_capacity))
    budget = YIELD_FIRST_STEPS
    while True:
        t_call = time.perf_counter()
        status = K.run_kernel(asm.ode, asm.encoder, setup.pair, cf, sv, wk, out, budget)
        if status == K.STATUS_YIELD:
            # Back in Python: a signal's handler runs here (main thread), and a worker
            # thread stops here when its batch is told to.
            if stop is not None and stop.is_set():
                raise _Halted
            budget = _next_budget(budget, time.perf_counter() - t_call)
            continue
        if status != K.STATUS_BUFFER_FULL:
            break
        full = sv.counts.max() >= out.spikes.shape[2]
        out = _grown(out, 2 * spike_cap if full else spike_cap,
                     2 * event_cap if event_cap and sv.ist[K.J_NEV] >= event_cap else event_cap)
        spike_cap, event_cap = out.spikes.shape[2], out.ev_t.shape[0]
    if asm.n_split:  # back from z to the state s = z + s_p(t) (a jump does not change s_p)
        sv.s[:] += asm.particular(sv.st[K.S_T])
        n_e = int(sv.ist[K.J_NEV])
        out.ev_x[:n_e] += asm.particular(out.ev_t[:n_e])[:, None, :]
    return status, cf, sv, out


def _next_budget(budget: int, seconds: float) -> int:
    """The step budget of the next kernel call, from the last call's ``seconds``: doubled
    while a call takes less than half of :data:`YIELD_SECONDS`, halved while it takes
    more than twice that, within [1, :data:`YIELD_MAX_STEPS`]."""
    if seconds < YIELD_SECONDS / 2:
        return min(2 * budget, YIELD_MAX_STEPS)
    if seconds > 2 * YIELD_SECONDS:
        return max(budget // 2, 1)
    return budget


def _stop_message(setup: _Setup, status: int, index: int, x_p0: np.ndarray, sv: K.KernelState,
                  case: str | None) -> str:
    """Why a trajectory stopped: the case, the initial condition, and for the Zeno guard
    the neuron, the time, its spike count and rate against the guard."""
    t_stop = float(sv.st[K.S_T])
    where = (f"{case}, " if case else "") + \
        f"initial condition #{index} (x_p0 = {np.array2string(x_p0, precision=4)})"
    if status == K.STATUS_ZENO:
        i, lo = divmod(int(sv.ist[K.J_FAIL]), 2)
        count = int(sv.counts[i, lo])
        rate = count / t_stop if t_stop > 0 else math.inf
        return (f"Zeno guard tripped at {where}: neuron ({i + 1},{lo + 1}) fired {count} times by "
                f"t = {t_stop:.9g} s (mean rate {rate:.4g} spikes/s), above the guard of "
                f"{setup.settings.max_rate:.4g} spikes/s per neuron (+ {setup.options.zeno_burst:g} "
                "spikes). Either the loop diverges (is it certified?), or it is (near) Zeno "
                "(check alpha = Delta and that A_f is Hurwitz), or the rate is genuine: then raise "
                "SimulationOptions.max_spike_rate (Python API).")
    return f"simulation stopped at {where}, t = {t_stop:.9g} s: {_STATUS_TEXT[status]}."


def _check_stop(setup: _Setup, status: int, index: int, x_p0: np.ndarray, sv: K.KernelState, case: str | None,
                on_zeno: str) -> str | None:
    """None when the trajectory reached the horizon; the message of a recorded Zeno stop;
    raises :class:`SimulationError` otherwise."""
    if status == K.STATUS_DONE:
        return None
    message = _stop_message(setup, status, index, x_p0, sv, case)
    if status == K.STATUS_ZENO and on_zeno == "record":
        return message
    raise SimulationError(message)


def _trajectory(setup: _Setup, x_p0: np.ndarray, cf: K.KernelSettings, sv: K.KernelState, out: K.KernelOutput,
                rec_t: np.ndarray, stopped: str | None) -> Trajectory:
    n_y = setup.asm.n_y
    counts = sv.counts.copy()
    spike_times = tuple((_frozen(out.spikes[i, 0, : counts[i, 0]]), _frozen(out.spikes[i, 1, : counts[i, 1]]))
                        for i in range(n_y))
    events = None
    if cf.events:
        n_e = int(sv.ist[K.J_NEV])
        events = SpikeEvents(t=_frozen(out.ev_t[:n_e]), I=_frozen(out.ev_I[:n_e]),
                             xi=_frozen(out.ev_xi[:n_e]), x_minus=_frozen(out.ev_x[:n_e, 0]),
                             x_plus=_frozen(out.ev_x[:n_e, 1]))
    env = None
    if setup.envelope is not None:
        env = EnvelopeCheck(envelope=setup.envelope, x0_norm=cf.env_x0,
                            min_margin=float(sv.st[K.S_MARGIN]), t_worst=float(sv.st[K.S_MARGIN_T]),
                            resolution=float(setup.options.atol))
    x_rec = out.rec_x[:, : cf.n_p]
    full = out.rec_x.shape[1] == setup.asm.n
    blocks = tuple((name, sl.start, sl.stop) for name, sl in setup.lowered.slices().items())
    return Trajectory(
        x_p0=_frozen(x_p0), spiking=cf.spiking, spike_times=spike_times,
        spike_counts=_frozen(counts), window_max_norm=float(sv.st[K.S_WMAX]),
        times=_frozen(rec_t), x_p=_frozen(x_rec), x_p_norm=_frozen(np.linalg.norm(x_rec, axis=1)),
        xi_final=_frozen(sv.xi), state_final=_frozen(sv.s), integral_y_final=_frozen(sv.I),
        envelope=env, events=events, n_steps=int(sv.ist[K.J_STEPS]),
        n_rejected=int(sv.ist[K.J_REJECTED]), stopped=stopped, t_end=float(sv.st[K.S_T]),
        states=_frozen(out.rec_x) if full else None, blocks=blocks,
    )


def _run_one(setup: _Setup, index: int, x_p0: np.ndarray, x_f0: np.ndarray, x_c0: np.ndarray,
             n_record: int, case: str | None = None, on_zeno: str = "raise",
             record_state: bool = False, x_g0: np.ndarray | None = None,
             xi0: np.ndarray | None = None) -> Trajectory:
    """Simulate one initial condition into a full :class:`Trajectory`."""
    status, cf, sv, out = _run_raw(setup, x_p0, x_f0, x_c0, n_record, record_state=record_state, x_g0=x_g0,
                                   xi0=xi0)
    stopped = _check_stop(setup, status, index, x_p0, sv, case, on_zeno)
    return _trajectory(setup, x_p0, cf, sv, out, out.rec_t, stopped)


#: Memory a batch may plan for (bytes): the per-initial-condition summary arrays plus
#: the kept trajectories' records.  Checked before a batch starts.
MEMORY_BUDGET_BYTES = 4 * 2**30


def _memory_limit() -> int:
    """:data:`MEMORY_BUDGET_BYTES`, or half the machine's memory when that is less."""
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        physical = 0
    return int(min(MEMORY_BUDGET_BYTES, physical // 2)) if physical > 0 else int(MEMORY_BUDGET_BYTES)


def _mb(n_bytes: float) -> str:
    mb = n_bytes / 2**20
    return f"{mb:.0f}" if mb >= 10 else f"{mb:.3g}"


def _check_memory(n_ic: int, n_keep: int, n_record: int, dims: dict[str, int]) -> None:
    """Refuse, before starting, a batch whose summaries and kept records exceed the
    memory limit (spike lists of kept trajectories come on top of the estimate)."""
    n_p, n_y = dims["n_p"], dims["n_y"]
    n = n_p + dims.get("n_g", 0) + dims["n_f"] + dims["n_c"]
    per_ic = 8 * (2 * n_p + n + 4 * n_y + 6)
    per_kept = 8 * n_record * (n_p + 2) + 8 * (3 * n + 4 * n_y) + 1024
    need = n_ic * per_ic + n_keep * per_kept
    limit = _memory_limit()
    if need > limit:
        if n_keep == n_ic:
            most = limit // (per_ic + per_kept)
            hint = f"at most {most} initial conditions with every trajectory kept (keep='all'), or keep fewer"
        else:
            most = max(0, (limit - n_keep * per_kept) // per_ic)
            hint = f"at most {most} initial conditions"
        raise SpecError(f"{n_ic} initial conditions need about {_mb(need)} MB of results, above the "
                        f"limit of {_mb(limit)} MB", path="simulation.initial_conditions",
                        found=n_ic, expected=hint + " (a coarser grid, or --max-ics)")


def _keep_indices(keep: str | Iterable[int] | None, n_ic: int) -> tuple[int, ...]:
    if keep is None:
        return ()
    if isinstance(keep, str):
        if keep != "all":
            raise SpecError("must be 'all', None or a sequence of indices", path="keep", found=keep)
        return tuple(range(n_ic))
    try:
        idx = sorted({int(k) for k in keep})
    except (TypeError, ValueError):
        raise SpecError("must be 'all', None or a sequence of indices", path="keep", found=keep) from None
    if idx and not 0 <= idx[0] <= idx[-1] < n_ic:
        raise SpecError("has an index outside the initial conditions", path="keep", found=idx,
                        expected=f"indices in [0, {n_ic - 1}]")
    return tuple(idx)


def simulate_batch(
    loop: ClosedLoop,
    initial_conditions: ArrayLike,
    x_f0: ArrayLike = 0.0,
    x_c0: ArrayLike = 0.0,
    horizon: float = 10.0,
    window: tuple[float, float] = (9.0, 10.0),
    *,
    continuous: bool = False,
    envelope: Envelope | tuple[float, float, float] | None = None,
    workers: int | None = None,
    options: SimulationOptions | None = None,
    n_record: int = 2000,
    record_events: bool = False,
    progress: Callable[[int, int], None] | None = None,
    keep: str | Iterable[int] | None = "all",
    on_zeno: str = "raise",
    case: str | None = None,
) -> BatchResult:
    """Simulate the loop from many initial plant states (THEORY sections 1 and 6).

    Parameters
    ----------
    loop
        The closed loop; its encoder gives thresholds, amplitudes and xi(0).
    initial_conditions
        n_ic x n_p initial plant states (one row = one trajectory).
    x_f0, x_c0
        Initial decoder and controller states (shared; a scalar is broadcast).
    horizon, window
        Simulated time [0, T] and the metric window [t0, t1] inside it.
    continuous
        Simulate the continuous baseline (no encoder; y fed to the decoder).
    envelope
        An :class:`Envelope` (or one term (c, sigma, b)) to validate
        |x_p(t)| <= min_k c_k exp(-sigma_k t)|X0| + b_k along every trajectory, at every
        checked instant (step ends, spikes, the grid of ``grid_dt``, the window ends).
    workers
        Threads (default ``os.cpu_count()``).
    options
        Numerical settings (:class:`SimulationOptions`).
    n_record
        Points of each decimated record (uniform in [0, T]) of a kept trajectory.
    record_events
        Keep per-jump records (time, int y, xi) for the invariant of THEORY section 2.
    progress
        Called as ``progress(done, total)`` once per finished initial condition.
    keep
        Which full trajectories to keep: ``"all"`` (default), None (summaries only:
        memory independent of the horizon) or a sequence of indices.
    on_zeno
        ``"raise"`` (default): a Zeno-guard stop raises :class:`SimulationError`;
        ``"record"``: it is recorded in ``BatchResult.stops`` (with what the
        trajectory did until then) and the batch goes on.
    case
        The case's label, named in stop messages.

    Returns
    -------
    BatchResult

    Raises
    ------
    SpecError
        For malformed inputs (shapes, horizon, window, envelope, options), and a batch
        whose results would exceed the memory limit or whose steps the work limit
        (``options.max_work``; both checked before starting).
    SimulationError
        When a trajectory trips the Zeno guard (``on_zeno="raise"``) or becomes
        non-finite.
    """
    options = SimulationOptions() if options is None else options
    t_start = time.perf_counter()
    if on_zeno not in ("raise", "record"):
        raise SpecError("must be 'raise' or 'record'", path="on_zeno", found=on_zeno)
    setup = _setup(loop, horizon, window, continuous, envelope, options, record_events)
    d = setup.lowered.dims
    ics = _check_ics(initial_conditions, d["n_p"])
    x_f0 = _check_state(x_f0, d["n_f"], "x_f0")
    x_c0 = _check_state(x_c0, d["n_c"], "x_c0")
    if workers is None:
        workers = os.cpu_count() or 1
    if not isinstance(workers, int) or workers < 1:
        raise SpecError("must be a positive integer", path="workers", found=workers)
    if int(n_record) < 2:
        raise SpecError("must be >= 2", path="n_record", found=n_record)
    n_ic = len(ics)
    kept_idx = _keep_indices(keep, n_ic)
    _check_memory(n_ic, len(kept_idx), int(n_record), d)
    _check_work(setup, n_ic, case)
    keep_set = set(kept_idx)
    summary = _Summaries.empty(setup, n_ic)
    kept: dict[int, Trajectory] = {}
    stops: dict[int, str] = {}
    lock = threading.Lock()

    def run(k: int, stop: threading.Event) -> None:
        n_rec = int(n_record) if k in keep_set else 2
        status, cf, sv, out = _run_raw(setup, ics[k], x_f0, x_c0, n_rec, store_spikes=k in keep_set, stop=stop)
        stopped = _check_stop(setup, status, k, ics[k], sv, case, on_zeno)
        summary.record(k, cf, sv)
        if stopped is not None:
            with lock:
                stops[k] = stopped
        if k in keep_set:
            kept[k] = _trajectory(setup, ics[k], cf, sv, out, out.rec_t, stopped)

    _run_parallel(run, n_ic, workers, progress)
    return BatchResult(
        horizon=setup.horizon, window=setup.window, continuous=continuous, x_p0=_frozen(ics),
        spike_counts=_frozen(summary.counts), window_max_norms=_frozen(summary.wmax),
        min_interspike=_frozen(summary.isi), final_states=_frozen(summary.finals), t_end=_frozen(summary.t_end),
        stops=tuple(sorted(stops.items())), envelope=setup.envelope,
        x0_norms=None if summary.x0n is None else _frozen(summary.x0n),
        envelope_margins=None if summary.margins is None else _frozen(summary.margins),
        envelope_t_worst=None if summary.t_worst is None else _frozen(summary.t_worst),
        resolution=float(options.atol), kept_indices=kept_idx, kept=tuple(kept[k] for k in kept_idx),
        wall_time_s=time.perf_counter() - t_start, options=asdict(options),
    )


@dataclass
class _Summaries:
    """The per-initial-condition results of a batch, filled in by the worker threads
    (each writes its own row)."""

    counts: np.ndarray
    wmax: np.ndarray
    isi: np.ndarray
    finals: np.ndarray
    t_end: np.ndarray
    x0n: np.ndarray | None
    margins: np.ndarray | None
    t_worst: np.ndarray | None

    @classmethod
    def empty(cls, setup: _Setup, n_ic: int) -> _Summaries:
        n_y, n = setup.asm.n_y, setup.asm.n
        env = setup.envelope is not None
        return cls(counts=np.zeros((n_ic, n_y, 2), np.int64), wmax=np.full(n_ic, -np.inf),
                   isi=np.full((n_ic, n_y, 2), np.inf), finals=np.zeros((n_ic, n)),
                   t_end=np.full(n_ic, setup.horizon), x0n=np.zeros(n_ic) if env else None,
                   margins=np.full(n_ic, np.inf) if env else None, t_worst=np.full(n_ic, np.nan) if env else None)

    def record(self, k: int, cf: K.KernelSettings, sv: K.KernelState) -> None:
        self.counts[k] = sv.counts
        self.wmax[k] = sv.st[K.S_WMAX]
        self.isi[k] = sv.isi[:, :, 1]
        self.finals[k] = sv.s
        self.t_end[k] = sv.st[K.S_T]
        if self.x0n is not None and self.margins is not None and self.t_worst is not None:
            self.x0n[k] = cf.env_x0
            self.margins[k] = sv.st[K.S_MARGIN]
            self.t_worst[k] = sv.st[K.S_MARGIN_T]


#: How long the calling thread waits at a time for its worker threads (s): it never
#: blocks without a timeout, so that a signal reaches it at once on every platform.
WAIT_SECONDS = 0.1


def _run_parallel(run: Callable[[int, threading.Event], None], n: int, workers: int,
                  progress: Callable[[int, int], None] | None) -> None:
    """``run(k, stop)`` for k = 0..n-1 on up to ``workers`` threads (the kernels release
    the GIL); ``progress(done, n)`` after each.  The first failure (by index) is re-raised
    here after every thread has stopped; no new index starts once one failed (the running
    ones finish: every index below the failed one has started, so the failure re-raised
    is the first of the batch whatever the number of threads).

    When this thread leaves early (a signal's exception: KeyboardInterrupt, the CLI's
    SystemExit on SIGTERM; a failure of ``progress``), ``stop`` is set: each running
    ``run`` abandons its trajectory at its next kernel slice (:func:`_run_raw`), and the
    threads are joined before the exception goes on, so that no worker outlives the batch.
    """
    lock = threading.Lock()
    next_index = iter(range(n))
    halt = threading.Event()  # no new index starts
    stop = threading.Event()  # the running ones are abandoned
    finished: queue.SimpleQueue[int | None] = queue.SimpleQueue()
    errors: list[tuple[int, BaseException]] = []

    def worker() -> None:
        while not halt.is_set():
            with lock:
                k = next(next_index, None)
            if k is None:
                return
            try:
                run(k, stop)
            except _Halted:
                return
            except BaseException as exc:  # noqa: BLE001 - re-raised in the calling thread
                with lock:
                    errors.append((k, exc))
                halt.set()
                finished.put(None)
                return
            finished.put(k)

    threads = [threading.Thread(target=worker, daemon=True, name=f"spikecert-simulate-{i}")
               for i in range(min(workers, n))]
    for th in threads:
        th.start()
    try:
        done = 0
        while done < n:
            try:
                k = finished.get(timeout=WAIT_SECONDS)
            except queue.Empty:
                continue
            if k is None:
                break
            done += 1
            if progress is not None:
                progress(done, n)
    except BaseException:
        stop.set()
        raise
    finally:
        halt.set()
        for th in threads:
            while th.is_alive():
                th.join(WAIT_SECONDS)
    if errors:
        raise min(errors, key=lambda e: e[0])[1]


def simulate_one(
    loop: ClosedLoop,
    x_p0: ArrayLike,
    x_f0: ArrayLike = 0.0,
    x_c0: ArrayLike = 0.0,
    horizon: float = 10.0,
    window: tuple[float, float] = (9.0, 10.0),
    *,
    continuous: bool = False,
    envelope: Envelope | tuple[float, float, float] | None = None,
    options: SimulationOptions | None = None,
    n_record: int = 20001,
    record_events: bool = True,
    on_zeno: str = "raise",
    case: str | None = None,
    record_state: bool = False,
    x_g0: ArrayLike | None = None,
    xi0: ArrayLike | None = None,
) -> Trajectory:
    """One trajectory with a dense record for figures (see :func:`simulate_batch`; a
    recorded Zeno stop is in ``Trajectory.stopped``).

    ``x_g0`` (the plant-input filter's state, default at rest) and ``xi0`` (the membrane
    potentials, n x 2 for the stacked neurons of every spiking link, each in [0, its
    threshold]; default the encoder's) complete the initial hybrid state: with them any
    state the certificate covers can be simulated (``spikecert falsify``).

    With ``record_state`` the record holds the whole smooth state X = (x_p, x_g, x_f,
    x_c) (``Trajectory.states``), not only x_p; with ``record_events`` as well, the
    trajectory is a complete hybrid arc (:func:`~spikecert.simulate.arc.hybrid_arc`):
    every jump's state just before and just after it is in ``Trajectory.events``."""
    options = SimulationOptions() if options is None else options
    setup = _setup(loop, horizon, window, continuous, envelope, options, record_events)
    d = setup.lowered.dims
    x_p0 = _check_ics(x_p0, d["n_p"])
    if x_p0.shape[0] != 1:
        raise SpecError(f"has shape {x_p0.shape}", path="simulation.x_p0", expected=f"{d['n_p']} numbers")
    if int(n_record) < 2:
        raise SpecError("must be >= 2", path="n_record", found=n_record)
    if on_zeno not in ("raise", "record"):
        raise SpecError("must be 'raise' or 'record'", path="on_zeno", found=on_zeno)
    n_g = setup.lowered.dims.get("n_g", 0)
    _check_work(setup, 1, case)
    return _run_one(setup, 0, x_p0[0], _check_state(x_f0, d["n_f"], "x_f0"),
                    _check_state(x_c0, d["n_c"], "x_c0"), int(n_record), case=case,
                    on_zeno=on_zeno, record_state=bool(record_state),
                    x_g0=None if x_g0 is None else _check_state(x_g0, n_g, "x_g0"),
                    xi0=None if xi0 is None else _check_potentials(xi0, setup.lowered.spike_encoder.thresholds))


def _check_potentials(value: ArrayLike, thresholds: np.ndarray) -> np.ndarray:
    """Initial membrane potentials: one per neuron, each in [0, its threshold]."""
    try:
        xi = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise SpecError("is not an array of numbers", path="simulation.xi0", found=value) from None
    if xi.shape != thresholds.shape or not np.all(np.isfinite(xi)) or np.any(xi < 0) or np.any(xi > thresholds):
        raise SpecError(f"has shape {xi.shape}" if xi.shape != thresholds.shape else "is outside [0, threshold]",
                        path="simulation.xi0", expected=f"{thresholds.shape[0]} x 2 potentials, each in [0, its "
                                                        "neuron's threshold]")
    return xi


def warmup() -> float:
    """Compile (or load from the numba cache) the kernels; returns the seconds taken.

    This covers every loop whose noise channels are zero or sums of sinusoids; a
    loop with another noise formula compiles one more kernel variant on first use
    (the encoder then calls the expression interpreter).

    Afterwards the warm marker of the kernels is written in their cache directory
    (``spikecert._jit``), with the seconds taken when the cache was cold: the
    estimate the CLI announces the next time the kernels must compile.
    """
    from .._jit import is_warm, record_warm
    from ..expr import parse_expr
    from ..model import Decoder, Encoder, LTIController, Plant, Signal

    cold = not is_warm()
    t0 = time.perf_counter()
    plant = Plant(A=[[-1.0]], B=[[1.0]], C=[[1.0]], y0=[1.0])
    loop = ClosedLoop(
        plant=plant, encoder=Encoder(thresholds=[[0.5, 0.5]]),
        decoder=Decoder(A=[[-1.0]], B=[[1.0]], C=[[1.0]]),
        controller=LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)), D=[[-0.1]]),
        noise=Signal(expressions=(parse_expr("0.1*sin(3*t)"),), bounds=(None,)),
        disturbance=Signal.zero(0),
    )
    simulate_one(loop, [0.0], horizon=0.5, window=(0.0, 0.5), n_record=2)
    simulate_one(loop, [0.0], horizon=0.5, window=(0.0, 0.5), n_record=2, continuous=True)
    seconds = time.perf_counter() - t0
    record_warm(seconds, compiled=cold)
    return seconds
