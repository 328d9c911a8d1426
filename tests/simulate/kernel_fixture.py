"""Bit-for-bit reference of the trajectory kernel (``data/kernel_reference.npz``).

``compute()`` simulates a small fixed set of runs: the reference example and the
cart-pendulum (every threshold of ``examples/*.toml`` and the continuous baseline, a few
initial conditions, short horizon, with an envelope and jump records), the summary-only
batch path (no spike times kept, two workers), a Zeno-guard stop, and an open loop
whose noise is not a sum of sinusoids (the encoder then calls the interpreter).  It
returns a flat ``{name: array}``.  The fixture was written by running this module with
the kernel before its split into helpers::

    PYTHONPATH=<old tree> .venv/bin/python tests/simulate/kernel_fixture.py

and ``test_kernel_regression`` asserts that the current kernel reproduces every array
exactly (``np.array_equal``, NaN equal to NaN; the jump records, which are large,
through a SHA-256 digest of their bytes).

Exact equality holds only on the platform that wrote the fixture: numpy's and numba's
sin, cos and exp are correctly rounded on none, and their last bit differs between CPUs
(numpy dispatches SIMD kernels by CPU features).  One ulp in a noise sample moves an
accepted step, hence the state after 0.6 s, by ~1e-9 relative.  The fixture therefore
records :func:`fingerprint` (those functions on a fixed probe); on another platform the
test compares integer arrays exactly and floats to the integrator's accuracy.  Bit-for-bit
equality of the split kernel with the pre-split one was established on the machine of
2026-12-15; the fixture was re-recorded with the same kernel on 2026-12-17, on a machine
whose sin/cos differ in the last bit.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
FIXTURE = HERE / "data" / "kernel_reference.npz"

HORIZON = 0.6
WINDOW = (0.3, 0.6)
ENVELOPE = (70.0, 0.5, 0.05)


def _digest(*arrays: np.ndarray) -> np.ndarray:
    """SHA-256 of the arrays' shapes and float64 bytes, as 32 uint8."""
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a, np.float64)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return np.frombuffer(h.digest(), np.uint8)


def _store(out: dict, key: str, tr) -> None:
    out[f"{key}/x_p"] = tr.x_p
    out[f"{key}/counts"] = tr.spike_counts
    out[f"{key}/spikes"] = np.concatenate([np.concatenate(ch) for ch in tr.spike_times])
    out[f"{key}/wmax"] = np.array([tr.window_max_norm])
    out[f"{key}/xi"] = tr.xi_final
    out[f"{key}/state"] = tr.state_final
    out[f"{key}/I"] = tr.integral_y_final
    out[f"{key}/steps"] = np.array([tr.n_steps, tr.n_rejected])
    out[f"{key}/t_end"] = np.array([tr.t_end])
    if tr.envelope is not None:
        out[f"{key}/margin"] = np.array([tr.envelope.min_margin, tr.envelope.t_worst, tr.envelope.x0_norm])
    if tr.events is not None:  # jump records (t, int y, xi): as a digest, they are large
        out[f"{key}/events_sha256"] = _digest(tr.events.t, tr.events.I, tr.events.xi)


FINGERPRINT_KEY = "platform/fingerprint"


def fingerprint() -> np.ndarray:
    """SHA-256 of numpy's and numba's sin, cos and exp on a fixed probe, as 32 uint8:
    equal fingerprints mean the elementary functions round alike."""
    import numba

    probe = np.linspace(-50.0, 50.0, 2001)

    @numba.njit(cache=False)
    def elementary(x):  # pragma: no cover - compiled
        out = np.empty((3, x.size))
        for i in range(x.size):
            out[0, i] = np.sin(x[i])
            out[1, i] = np.cos(x[i])
            out[2, i] = np.exp(x[i] / 10)
        return out

    return _digest(np.sin(probe), np.cos(probe), np.exp(probe / 10), elementary(probe))


def compute() -> dict[str, np.ndarray]:
    """The runs on the path the fixture recorded: with no sinusoid split off the ODE
    (``SPLIT_MAX_COND`` below 1; the split path of issue 28 is held to this one by
    ``test_split.py``)."""
    from spikecert.simulate import _assemble

    kept = _assemble.SPLIT_MAX_COND
    _assemble.SPLIT_MAX_COND = 0.5
    try:
        return _compute()
    finally:
        _assemble.SPLIT_MAX_COND = kept


def _compute() -> dict[str, np.ndarray]:
    sys.path.insert(0, str(HERE))
    from simloops import open_loop

    from spikecert.simulate import SimulationOptions, simulate_batch, simulate_one
    from spikecert.spec import load_spec

    out: dict[str, np.ndarray] = {}
    for name, picks in (("single_link_manipulator", (0, 37, 73)), ("cart_pendulum", (0, 4, 8))):
        study = load_spec(ROOT / "examples" / f"{name}.toml")
        sim = study.simulation
        ics = sim.initial_conditions[list(picks)]
        cases = [(f"d{d:g}", loop, False) for d, loop in zip(study.deltas, study.loops)]
        cases.append(("cont", study.loops[0], True))
        for label, loop, continuous in cases:
            for k, x0 in zip(picks, ics):
                tr = simulate_one(loop, x0, sim.x_f0, sim.x_c0, HORIZON, WINDOW, continuous=continuous,
                                  envelope=ENVELOPE, n_record=41, record_events=not continuous)
                _store(out, f"{name}/{label}/ic{k}", tr)
            res = simulate_batch(loop, ics, sim.x_f0, sim.x_c0, HORIZON, WINDOW, continuous=continuous,
                                 envelope=ENVELOPE, workers=2, keep=None)
            key = f"{name}/{label}/batch"
            out[f"{key}/counts"] = res.spike_counts
            out[f"{key}/wmax"] = res.window_max_norms
            out[f"{key}/isi"] = res.min_interspike
            out[f"{key}/finals"] = res.final_states
            out[f"{key}/t_end"] = res.t_end
            out[f"{key}/margins"] = res.envelope_margins
            out[f"{key}/t_worst"] = res.envelope_t_worst
        # The Zeno guard: a guard far below the genuine rate stops the run early.
        tr = simulate_one(study.loops[0], ics[0], sim.x_f0, sim.x_c0, HORIZON, WINDOW, n_record=41,
                          options=SimulationOptions(max_spike_rate=20.0), on_zeno="record")
        assert tr.stopped is not None
        _store(out, f"{name}/zeno", tr)
    loop = open_loop([0.3, -0.2], noise=("0.5*tanh(3*sin(40*t))", "0.2*sin(7*t)"),
                     threshold=0.01, A_f=-np.eye(2), B_f=np.eye(2))
    tr = simulate_one(loop, [0.0], horizon=HORIZON, window=WINDOW, n_record=41, record_events=True)
    _store(out, "open_generic", tr)
    return out


if __name__ == "__main__":
    FIXTURE.parent.mkdir(exist_ok=True)
    arrays = compute()
    arrays[FINGERPRINT_KEY] = fingerprint()
    np.savez_compressed(FIXTURE, **arrays)
    print(f"{FIXTURE}: {len(arrays)} arrays, {FIXTURE.stat().st_size / 1024:.1f} kB")
