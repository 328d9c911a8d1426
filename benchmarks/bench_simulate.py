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
   mean window norm (< 1 %).

The machine is shared: the load average is printed before and after, and CPU time is
reported next to wall time so a loaded run can be read.
"""

from __future__ import annotations

import argparse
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

from spikecert.simulate import SimulationOptions, simulate_batch, simulate_one, warmup  # noqa: E402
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
                         worst=res.worst_window_max_norm, wall=res.wall_time_s, cpu=c))
    return rows, wall, cpu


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
    out("| case | mean spike rate (1/s) | mean window max norm | worst window max norm | wall (s) | CPU (s) |")
    out("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        out(f"| {r['name']} | {r['rate']:.2f} | {r['mean']:.5f} | {r['worst']:.5f} | {r['wall']:.2f} "
            f"| {r['cpu']:.2f} |")
    out()
    out(f"**Whole workload: {wall:.2f} s wall, {cpu:.2f} s CPU** (target <= 10 s wall on 2 cores; "
        f"CPU / {args.workers} = {cpu / args.workers:.2f} s is the wall time of an unloaded machine)")
    out()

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
