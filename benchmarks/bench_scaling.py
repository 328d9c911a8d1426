"""How the simulation of a certified case scales: initial conditions, horizon, workers.

Run from the repository root::

    .venv/bin/python benchmarks/bench_scaling.py            # print the tables
    .venv/bin/python benchmarks/bench_scaling.py --quick    # a smaller set, to try the script
    .venv/bin/python benchmarks/bench_scaling.py --write    # also its block of RESULTS.md

It simulates one case of ``examples/single_link_manipulator.toml`` (the reference
example, THEORY section 6; ``--delta``, default the middle threshold 0.1) against its
certificate exactly as ``spikecert simulate`` does (:func:`spikecert.simulate.study.run_case`:
envelope checked on every trajectory, no trajectory record kept), and measures

1. wall time, CPU time and peak memory against the number of initial conditions
   (10 to 10 000, horizon 10, 2 threads);
2. the same against the horizon (10 to 100 s, 100 initial conditions, 2 threads);
3. the same against the workers at 1000 initial conditions, horizon 10: 1 thread,
   2 threads (the simulator's nogil thread pool), and a Dask ``LocalCluster`` of 2 worker
   processes x 1 thread (the initial conditions in 8 chunks, one task each, summaries
   returned; kernels warmed on each worker before the clock starts, cluster start-up
   timed apart).

More initial conditions than the spec's 100 are the spec's grid repeated (every
trajectory is simulated; the mix of initial states, so the cost per trajectory, stays
the same at every size, and every state stays inside the certified initial set).  Each
measurement runs in a fresh process (so its peak resident memory is its own), which
loads the certificate from a cache filled once at the start; the LocalCluster's memory
is the largest of its worker processes'.  The machine's load average is printed before
and after: on a shared machine CPU time is the figure to read.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _markers import Report, write_block  # noqa: E402  (benchmarks/ is this script's directory)
from bench_simulate import cpu_model  # noqa: E402

SPEC = ROOT / "examples" / "single_link_manipulator.toml"
CHUNKS = 8  # tasks of the LocalCluster run


def _setup(delta: float):
    """The study, the case of threshold ``delta`` and its certified bound (from the cache)."""
    from spikecert.certify.cache import load_cached
    from spikecert.frames import delta_of
    from spikecert.spec import load_spec

    study = load_spec(SPEC)
    cert = load_cached(study)
    if cert is None:
        raise SystemExit("bench_scaling: the certificate is not in the cache (run without --one)")
    case = next(c for c in study.cases if not c.continuous and delta_of(c.threshold) == delta)
    return study, case, cert.bound(case)


def _ics(study, n: int):
    import numpy as np

    base = study.simulation.initial_conditions
    return np.resize(base, (n, base.shape[1]))  # the spec's grid, repeated


def _window(study, horizon: float) -> tuple[float, float]:
    """The metric window of ``--horizon`` (:func:`spikecert.model.window_for`)."""
    from spikecert.model import window_for

    return window_for(tuple(study.simulation.window), study.simulation.horizon, horizon)


def _simulate(case, bound, ics, x_f0, x_c0, horizon, window, workers: int = 1) -> dict:
    """Simulate ``ics`` against the certified bound as ``spikecert simulate`` does; the
    figures kept (also one LocalCluster task's result: small to send back)."""
    from spikecert.simulate import SimulationOptions
    from spikecert.simulate.study import run_case

    run, _opts, _zeno = run_case(case, bound, ics, x_f0, x_c0, horizon, window, options=SimulationOptions(),
                                 workers=workers)
    b = run.batch
    return dict(worst=float(max(b.window_max_norms)), violations=int(sum(m < 0 for m in b.envelope_margins)))


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: kilobytes


def one(config: dict) -> dict:
    """A measurement, in this (fresh) process."""
    from spikecert.simulate import warmup

    warmup()
    study, case, bound = _setup(config["delta"])
    sim = study.simulation
    ics = _ics(study, config["n_ics"])
    T = config["horizon"]
    window = _window(study, T)
    if config["executor"] == "threads":
        c0, t0 = time.process_time(), time.perf_counter()
        figures = _simulate(case, bound, ics, sim.x_f0, sim.x_c0, T, window, workers=config["workers"])
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        return dict(config, wall=wall, cpu=cpu, peak_mb=_peak_mb(), start=0.0, **figures)
    import numpy as np
    from dask.distributed import Client, LocalCluster

    t0 = time.perf_counter()
    with LocalCluster(n_workers=config["workers"], threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.run(warmup)
        start = time.perf_counter() - t0
        cpu0 = sum(client.run(time.process_time).values())
        t0 = time.perf_counter()
        futures = [client.submit(_simulate, case, bound, part, sim.x_f0, sim.x_c0, T, window, pure=False)
                   for part in np.array_split(ics, CHUNKS)]
        parts = client.gather(futures)
        wall = time.perf_counter() - t0
        cpu = sum(client.run(time.process_time).values()) - cpu0
        worker_mb = max(client.run(_peak_mb).values())
    return dict(config, wall=wall, cpu=cpu, peak_mb=max(worker_mb, _peak_mb()), start=start,
                worst=max(p["worst"] for p in parts), violations=sum(p["violations"] for p in parts))


def measure(config: dict, cache: str) -> dict:
    env = dict(os.environ, SPIKECERT_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, __file__, "--one", json.dumps(config)], env=env, cwd=ROOT,
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"bench_scaling: {config} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--delta", type=float, default=0.1, help="the threshold simulated (default 0.1)")
    parser.add_argument("--quick", action="store_true", help="10 and 100 initial conditions, horizons 10 and 20")
    parser.add_argument("--write", action="store_true",
                        help="replace this script's block of benchmarks/RESULTS.md (benchmarks/_markers.py)")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(json.loads(args.one))))
        return

    from spikecert.certify import certify
    from spikecert.certify.cache import store
    from spikecert.spec import load_spec

    load0 = os.getloadavg()
    out = Report()
    out("## Scaling of the simulation (benchmarks/bench_scaling.py)\n")
    out(f"- date: {dt.datetime.now().isoformat(timespec='seconds')}")
    out(f"- machine: {cpu_model()}, {os.cpu_count()} logical cores, "
        f"{platform.system()} {platform.release()}; python {platform.python_version()}")
    out(f"- load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    out(f"- case: Delta = {args.delta:g} of {SPEC.relative_to(ROOT)}, checked against its certified envelope\n")
    sizes = (10, 100) if args.quick else (10, 100, 1000, 10000)
    horizons = (10.0, 20.0) if args.quick else (10.0, 30.0, 100.0)
    n_workers = 100 if args.quick else 1000
    with tempfile.TemporaryDirectory() as cache:
        os.environ["SPIKECERT_CACHE_DIR"] = cache
        study = load_spec(SPEC)
        store(study, certify(study))
        base = dict(delta=args.delta, horizon=10.0, n_ics=100, executor="threads", workers=2)
        tables = [
            ("initial conditions (horizon 10, 2 threads)", "ICs", "n_ics",
             [dict(base, n_ics=n) for n in sizes]),
            ("horizon (100 initial conditions, 2 threads)", "horizon (s)", "horizon",
             [dict(base, horizon=T) for T in horizons]),
            (f"workers ({n_workers} initial conditions, horizon 10)", "workers", "label",
             [dict(base, n_ics=n_workers, workers=1, label="1 thread"),
              dict(base, n_ics=n_workers, workers=2, label="2 threads"),
              dict(base, n_ics=n_workers, workers=2, executor="dask", label="LocalCluster, 2 processes")]),
        ]
        for title, head, key, configs in tables:
            out(f"### Against {title}\n")
            out(f"| {head} | wall (s) | CPU (s) | wall per IC (ms) | peak RSS (MB) | worst window norm "
                "| envelope violations |")
            out("|---|---:|---:|---:|---:|---:|---:|")
            for config in configs:
                r = measure(config, cache)
                label = r[key] if key != "horizon" else f"{r['horizon']:g}"
                start = f" (+{r['start']:.1f} s cluster start)" if r["executor"] == "dask" else ""
                out(f"| {label} | {r['wall']:.2f}{start} | {r['cpu']:.2f} | {1000 * r['wall'] / r['n_ics']:.2f} "
                    f"| {r['peak_mb']:.0f} | {r['worst']:.5f} | {r['violations']} |")
            out()
    load1 = os.getloadavg()
    out(f"Load average at the end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    if args.write:
        write_block("bench_scaling", out.text())


if __name__ == "__main__":
    main()
