"""Benchmark of the hybrid simulator on the reference workload (THEORY section 6).

Run from the repository root::

    .venv/bin/python benchmarks/bench_simulate.py            # print the report
    .venv/bin/python benchmarks/bench_simulate.py --write    # also its block of RESULTS.md

It measures, on ``examples/single_link_manipulator.toml``:

1. compile time of the kernels, cold (empty numba cache, in a subprocess) and warm
   (loading the cache);
2. wall and CPU time of the whole workload (100 ICs x (3 thresholds + continuous
   baseline), horizon 10, 500 Hz noise resolved) with 2 workers, and its table;
3. the scipy ``solve_ivp`` reference with restarted terminal events
   (:func:`spikecert.simulate.reference.reference_simulate`) on a subset (2 ICs x each
   threshold, horizon ``--scipy-horizon``), against the compiled simulator on the same
   subset (1 worker), and the extrapolation of the scipy time to the spiking part of
   the workload: subset time x (100 / 2) x (10 / horizon);
4. convergence: rtol/atol tightened 10x changes the mean spike rate (< 0.1 %) and the
   mean window norm (< 1 %);
5. the machine's yardstick (issue 28): an independent fixed-step classical RK4
   (:func:`rk4_run`, numba, step 1/(8 f) = 2.5e-4 s for the 500 Hz noise, the membrane
   potentials integrated with the state, spikes fired at step ends) on 4 initial
   conditions of each case, in the same run: the workload's CPU over the RK4's (target
   <= 1.5), and the baseline against its own run without noise (target <= 2).

The machine is shared: the load average is printed before and after, and CPU time is
reported next to wall time so a loaded run can be read.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _markers import write_block  # noqa: E402

from spikecert.model import Signal  # noqa: E402
from spikecert.simulate import SimulationOptions, _assemble, simulate_batch, simulate_one, warmup  # noqa: E402
from spikecert.simulate.reference import reference_simulate  # noqa: E402
from spikecert.spec import load_spec  # noqa: E402

SPEC = ROOT / "examples" / "single_link_manipulator.toml"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def cold_compile_seconds() -> float:
    """warmup() in a fresh interpreter with an empty numba cache."""
    code = "from spikecert.simulate import warmup; print(warmup())"
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                             check=True, cwd=ROOT)
    return float(out.stdout.strip().splitlines()[-1])


@numba.njit(cache=False, nogil=True)
def _rk4_rhs(s, t, M, kvec, E_nl, H_nl, phi_a, phi_b, phi0, E_ext, e_ptr, e_a, e_w, e_ph, C_y, y0, w_ptr, w_a, w_w,
             w_ph, spiking, out):
    """d/dt of (s, xi): the loop's ODE (phi_j(z) = phi_a_j sin(z + phi_b_j), the
    manipulator's) and, in spiking mode, xi' = (max(0, y), max(0, -y)) per channel."""
    n = s.shape[0] - 2 * C_y.shape[0]
    for i in range(n):
        acc = kvec[i]
        for j in range(n):
            acc += M[i, j] * s[j]
        out[i] = acc
    for j in range(H_nl.shape[0]):
        z = 0.0
        for q in range(n):
            z += H_nl[j, q] * s[q]
        val = phi_a[j] * np.sin(z + phi_b[j]) - phi0[j]
        for i in range(n):
            out[i] += E_nl[i, j] * val
    for k in range(E_ext.shape[1]):
        v = 0.0
        for q in range(e_ptr[k], e_ptr[k + 1]):
            v += e_a[q] * np.cos(e_w[q] * t + e_ph[q])
        for i in range(n):
            out[i] += E_ext[i, k] * v
    if spiking:
        for c in range(C_y.shape[0]):
            y = y0[c]
            for i in range(n):
                y += C_y[c, i] * s[i]
            for q in range(w_ptr[c], w_ptr[c + 1]):
                y += w_a[q] * np.cos(w_w[q] * t + w_ph[q])
            out[n + 2 * c] = max(0.0, y)
            out[n + 2 * c + 1] = max(0.0, -y)


@numba.njit(cache=False, nogil=True)
def _rk4(s, h, n_steps, M, kvec, E_nl, H_nl, phi_a, phi_b, phi0, E_ext, e_ptr, e_a, e_w, e_ph, C_y, y0, w_ptr, w_a,
         w_w, w_ph, thr, amp, J, spiking):
    """n_steps classical RK4 steps of (s, xi) from t = 0; spikes fired at step ends."""
    m = s.shape[0]
    n = m - 2 * C_y.shape[0]
    k1, k2, k3, k4, tmp = np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m)
    spikes = 0
    args = (M, kvec, E_nl, H_nl, phi_a, phi_b, phi0, E_ext, e_ptr, e_a, e_w, e_ph, C_y, y0, w_ptr, w_a, w_w, w_ph,
            spiking)
    for step in range(n_steps):
        t = step * h
        _rk4_rhs(s, t, *args, k1)
        for i in range(m):
            tmp[i] = s[i] + 0.5 * h * k1[i]
        _rk4_rhs(tmp, t + 0.5 * h, *args, k2)
        for i in range(m):
            tmp[i] = s[i] + 0.5 * h * k2[i]
        _rk4_rhs(tmp, t + 0.5 * h, *args, k3)
        for i in range(m):
            tmp[i] = s[i] + h * k3[i]
        _rk4_rhs(tmp, t + h, *args, k4)
        for i in range(m):
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        if spiking:
            for c in range(C_y.shape[0]):
                for lo in range(2):
                    while s[n + 2 * c + lo] >= thr[c, lo]:
                        s[n + 2 * c + lo] -= thr[c, lo]
                        g = amp[c, 0] if lo == 0 else -amp[c, 1]
                        for i in range(n):
                            s[i] += J[i, c] * g
                        spikes += 1
    return spikes


def rk4_run(loop, continuous: bool, x_p0, x_f0, x_c0, horizon: float, h: float) -> int:
    """The yardstick: one trajectory of ``loop`` by fixed-step RK4 of step ``h``, from
    the loop's matrices with nothing split off; returns its spike count."""
    kept = _assemble.SPLIT_MAX_COND
    _assemble.SPLIT_MAX_COND = 0.5  # the whole ODE, noise included, as written
    try:
        asm = _assemble.assemble(loop.lower(), continuous=continuous, max_step=0.1, signal_dt=2e-4,
                                 piece_capacity=64, atol=1e-11)
    finally:
        _assemble.SPLIT_MAX_COND = kept
    ode, enc = asm.ode, asm.encoder
    assert not np.any(ode.ext_gen >= 0) and not np.any(enc.w_gen >= 0), "sums of sinusoids only"
    nl = loop.plant.nonlinearity  # phi_j(z) = -a sin(z + x1s), read back from phi at two points
    phi_a = np.zeros(ode.H_nl.shape[0])
    phi_b = np.zeros(ode.H_nl.shape[0])
    for r, k in enumerate(ode.phi_prog):
        f = nl.phi[0 if nl.m == 1 else k]
        v0, v1 = f.evaluate({"z": 0.0}), f.evaluate({"z": np.pi / 2})
        phi_a[r] = np.hypot(v0, v1)
        phi_b[r] = np.arctan2(v0, v1)
    s0 = loop.lower().initial_state(x_p0, x_f0, x_c0, None)
    n_y = 0 if continuous else asm.n_y
    s = np.concatenate([s0, np.zeros(2 * n_y)])
    C_y = enc.C_y if not continuous else np.zeros((0, s0.shape[0]))
    return _rk4(s, h, int(round(horizon / h)), ode.M, ode.kvec, ode.E_nl, ode.H_nl, phi_a, phi_b, ode.phi0, ode.E_ext,
                ode.ext_ptr, ode.ext_a, ode.ext_w, ode.ext_ph, C_y, enc.y0, enc.w_ptr, enc.w_a, enc.w_w, enc.w_ph,
                enc.thr, enc.amp, enc.J, not continuous)


def run_workload(study, options: SimulationOptions, workers: int):
    """Every threshold and the baseline; returns rows and total wall/CPU seconds."""
    sim = study.simulation
    rows = []
    wall = cpu = 0.0
    cases = [(c.label, c.loop, c.continuous) for c in study.spiking_cases + study.cases[:1]]
    for name, loop, continuous in cases:
        c0 = time.process_time()
        res = simulate_batch(loop, sim.initial_conditions, sim.x_f0, sim.x_c0, sim.horizon, sim.window,
                             continuous=continuous, workers=workers, options=options)
        c = time.process_time() - c0
        wall += res.wall_time_s
        cpu += c
        rows.append(dict(name=name, rate=res.mean_spike_rate, mean=res.mean_window_max_norm,
                         worst=res.worst_window_max_norm, wall=res.wall_time_s, cpu=c,
                         steps=float(np.mean([t.n_steps for t in res.kept]))))
    return rows, wall, cpu


def yardstick(study, options: SimulationOptions, workload_cpu: float, rows: list[dict], out) -> None:
    """Section 5: the fixed-step RK4 on 4 initial conditions of each case, and the baseline
    without its noise, against the workload just measured."""
    sim = study.simulation
    picks = [0, 37, 55, 73]
    h = 1.0 / (8 * 500)
    cases = [(c.label, c.loop, c.continuous) for c in study.spiking_cases + study.cases[:1]]
    rk4_run(cases[-1][1], True, sim.initial_conditions[0], sim.x_f0, sim.x_c0, 0.01, h)  # compile
    rk4_run(cases[0][1], False, sim.initial_conditions[0], sim.x_f0, sim.x_c0, 0.01, h)
    c0 = time.process_time()
    spikes = {name: sum(rk4_run(loop, cont, sim.initial_conditions[k], sim.x_f0, sim.x_c0, sim.horizon, h)
                        for k in picks) for name, loop, cont in cases}
    rk4_cpu = time.process_time() - c0
    base = study.cases[0]
    quiet = dataclasses.replace(base.loop, noise=Signal.zero(len(base.loop.noise.expressions)))
    c0 = time.process_time()
    res = simulate_batch(quiet, sim.initial_conditions, sim.x_f0, sim.x_c0, sim.horizon, sim.window,
                         continuous=True, workers=2, options=options)
    quiet_cpu = time.process_time() - c0
    base_cpu = next(r["cpu"] for r in rows if r["name"] == base.label)
    kept = _assemble.SPLIT_MAX_COND
    _assemble.SPLIT_MAX_COND = 0.5  # before issue 28: the noise stays in the ODE, steps <= 1/(8 f)
    try:
        c0 = time.process_time()
        before = simulate_batch(base.loop, sim.initial_conditions, sim.x_f0, sim.x_c0, sim.horizon, sim.window,
                                continuous=True, workers=2, options=options)
        before_cpu = time.process_time() - c0
    finally:
        _assemble.SPLIT_MAX_COND = kept
    before_steps = np.mean([t.n_steps for t in before.kept])
    spiking_cpu = workload_cpu - base_cpu
    out("### The machine's yardstick: fixed-step RK4 (issue 28)")
    out()
    out(f"Classical RK4, step {h:g} s (1/(8 f), 500 Hz), numba, one thread, ICs #{', #'.join(map(str, picks))} of "
        f"every case, horizon {sim.horizon:g} s, the potentials integrated with the state and spikes fired at "
        "step ends (not exact: a yardstick of cost, not of accuracy).")
    out()
    out("| | CPU (s) | target |")
    out("|---|---:|---:|")
    out(f"| baseline before issue 28 (noise in the ODE, {before_steps:.0f} steps per IC) | {before_cpu:.2f} | |")
    out(f"| the workload before issue 28 (the spiking cases are unchanged: nothing to split) "
        f"| {spiking_cpu + before_cpu:.2f} | |")
    out(f"| RK4, 4 ICs x {len(cases)} cases | {rk4_cpu:.2f} | |")
    out(f"| spikecert, the workload (100 ICs x {len(cases)} cases) | {workload_cpu:.2f} | |")
    out(f"| ratio before issue 28 / RK4 | {(spiking_cpu + before_cpu) / rk4_cpu:.2f} | |")
    out(f"| **ratio workload / RK4** | **{workload_cpu / rk4_cpu:.2f}** | <= 1.5 |")
    out(f"| baseline with its noise (100 ICs) | {base_cpu:.2f} | |")
    out(f"| baseline without noise (100 ICs, {np.mean([t.n_steps for t in res.kept]):.0f} steps per IC) "
        f"| {quiet_cpu:.2f} | |")
    out(f"| **ratio baseline / no noise** | **{base_cpu / quiet_cpu:.2f}** | <= 2 |")
    out()
    out("RK4 spike counts (4 ICs): " + ", ".join(f"{name}: {n}" for name, n in spikes.items()))
    out()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--write", action="store_true",
                        help="replace this script's block of benchmarks/RESULTS.md (benchmarks/_markers.py)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--scipy-horizon", type=float, default=0.5)
    parser.add_argument("--skip-cold", action="store_true", help="skip the cold-compile subprocess")
    args = parser.parse_args()

    lines: list[str] = []

    def out(text: str = "") -> None:
        print(text, flush=True)
        lines.append(text)

    load0 = os.getloadavg()
    out("## Simulator benchmark (benchmarks/bench_simulate.py)")
    out()
    out(f"- date: {dt.datetime.now().isoformat(timespec='seconds')}")
    out(f"- machine: {cpu_model()}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}")
    out(f"- python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}")
    out(f"- load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} (shared machine)")
    out()

    out("### Compile time")
    out()
    if not args.skip_cold:
        out(f"- cold (empty numba cache, fresh process): {cold_compile_seconds():.1f} s")
    out(f"- warm (kernels loaded from the cache, this process): {warmup():.2f} s")
    out()

    study = load_spec(SPEC)
    options = SimulationOptions()
    out(f"### Reference workload: 100 ICs x (3 thresholds + baseline), horizon "
        f"{study.simulation.horizon:g}, window {tuple(study.simulation.window)}, {args.workers} workers")
    out()
    out(f"Options: rtol = {options.rtol:g}, atol = {options.atol:g}, max_step = {options.max_step:g}, "
        f"grid_dt = {options.grid_dt:g} (500 Hz noise: exact in the encoder; baseline steps <= 1/(8 f))")
    out()
    rows, wall, cpu = run_workload(study, options, args.workers)
    out("| case | mean spike rate (1/s) | mean window max norm | worst window max norm | steps per IC | wall (s) "
        "| CPU (s) |")
    out("|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        out(f"| {r['name']} | {r['rate']:.2f} | {r['mean']:.5f} | {r['worst']:.5f} | {r['steps']:.0f} "
            f"| {r['wall']:.2f} | {r['cpu']:.2f} |")
    out()
    out(f"**Whole workload: {wall:.2f} s wall, {cpu:.2f} s CPU** (target <= 10 s wall on 2 cores; "
        f"CPU / {args.workers} = {cpu / args.workers:.2f} s is the wall time of an unloaded machine)")
    out()

    yardstick(study, options, cpu, rows, out)

    out("### scipy solve_ivp reference (DOP853, rtol = atol = 1e-12, restarted terminal events)")
    out()
    T = args.scipy_horizon
    ics = study.simulation.initial_conditions[[37, 73]]
    out(f"Subset: ICs #37 and #73, horizon {T:g} s, each threshold; compiled simulator on the same subset, 1 thread.")
    out()
    out("| Delta | scipy (s) | compiled (s) | speed-up | spikes (both) | scipy extrapolated to 100 ICs x 10 s (s) |")
    out("|---|---:|---:|---:|---:|---:|")
    scipy_total = ours_total = extrap_total = 0.0
    for case in study.spiking_cases:
        d, loop = case.text(), case.loop
        t0 = time.perf_counter()
        refs = [reference_simulate(loop, x0, study.simulation.x_f0, study.simulation.x_c0, T) for x0 in ics]
        t_scipy = time.perf_counter() - t0
        t0 = time.perf_counter()
        ours = [simulate_one(loop, x0, study.simulation.x_f0, study.simulation.x_c0, T, (0.0, T), n_record=2)
                for x0 in ics]
        t_ours = time.perf_counter() - t0
        same = all(np.array_equal([len(s) for ch in a.spike_times for s in ch],
                                  [len(s) for ch in b.spike_times for s in ch]) for a, b in zip(ours, refs))
        spikes = sum(tr.n_spikes for tr in ours)
        extrap = t_scipy * (100 / len(ics)) * (study.simulation.horizon / T)
        scipy_total += t_scipy
        ours_total += t_ours
        extrap_total += extrap
        out(f"| {d} | {t_scipy:.2f} | {t_ours:.4f} | {t_scipy / t_ours:.0f}x | {spikes}"
            f"{'' if same else ' (counts differ!)'} | {extrap:.0f} |")
    spiking_wall = sum(r["wall"] for r in rows[:3])
    out()
    out(f"Subset totals: scipy {scipy_total:.2f} s, compiled {ours_total:.4f} s: "
        f"**{scipy_total / ours_total:.0f}x** on the same work, single thread.")
    out(f"Extrapolated scipy time of the spiking part of the workload: {extrap_total:.0f} s (one core) vs "
        f"{spiking_wall:.2f} s measured wall here with {args.workers} workers: "
        f"**{extrap_total / spiking_wall:.0f}x**.")
    out()

    out("### Convergence: rtol, atol tightened 10x")
    out()
    tight = SimulationOptions(rtol=options.rtol / 10, atol=options.atol / 10)
    rows_t, wall_t, _ = run_workload(study, tight, args.workers)
    out(f"rtol = {tight.rtol:g}, atol = {tight.atol:g} (wall {wall_t:.2f} s)")
    out()
    out("| case | rel. change of mean spike rate | rel. change of mean window norm | worst-norm change |")
    out("|---|---:|---:|---:|")
    ok = True
    for a, b in zip(rows, rows_t):
        dr = abs(b["rate"] - a["rate"]) / a["rate"] if a["rate"] else 0.0
        dn = abs(b["mean"] - a["mean"]) / a["mean"]
        dw = abs(b["worst"] - a["worst"]) / a["worst"]
        ok &= dr < 1e-3 and dn < 1e-2
        out(f"| {a['name']} | {dr:.2e} | {dn:.2e} | {dw:.2e} |")
    out()
    out(f"Criterion (rate < 0.1 %, mean norm < 1 %): {'met' if ok else 'NOT met'}.")
    load1 = os.getloadavg()
    out()
    out(f"Load average at the end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    if args.write:
        write_block("bench_simulate", "\n".join(lines))


if __name__ == "__main__":
    main()
