"""How the compositional certificate of a network scales with the number of agents.

Run from the repository root::

    .venv/bin/python benchmarks/bench_network.py            # print the table
    .venv/bin/python benchmarks/bench_network.py --quick    # N <= 100, to try the script
    .venv/bin/python benchmarks/bench_network.py --write    # also its block of NETWORK.md

For N = 6 ... 1000 it builds THEORY 10.4's ring (``examples/ring_6.toml`` with ``count =
N``) in two forms, and measures the CPU time of reading the spec (``load_network_data``)
and of :func:`spikecert.certify.network.certify_network`, each in this process, best of
three:

1. *one template*: every agent equal (the bundled ring): the agents' kernels are computed
   once, the rest is the sparse gain matrix and Lemma 10.3's test;
2. *N templates*: each agent's coupling differs by a factor 1 + k 1e-3 (``per_agent``),
   so every agent's kernels are computed: the cost of N distinct agents.

Both should grow linearly in N (THEORY 10.2, *Cost*). The machine's load average is
printed: on a shared machine the CPU time is the figure to read.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _markers import Report, write_block  # noqa: E402  (benchmarks/ is this script's directory)
from bench_simulate import cpu_model  # noqa: E402

SPEC = ROOT / "examples" / "ring_6.toml"
SIZES = (6, 30, 100, 300, 1000)


def ring(N: int, distinct: bool) -> dict:
    data = tomllib.loads(SPEC.read_text(encoding="utf-8"))
    agent = data["network"]["agents"][0]
    agent["count"] = N
    if distinct:
        agent["per_agent"] = {"g": [1.5 * (1 + 1e-3 * k) / (1 + 1e-3 * N) for k in range(N)]}
        agent["controller"] = {"D": [["g"]]}
    return data


def measure(N: int, distinct: bool, repeats: int = 3) -> tuple[float, float, object]:
    from spikecert.certify.network import certify_network
    from spikecert.spec.network import load_network_data

    best_load = best_cert = float("inf")
    cert = None
    for _ in range(repeats):
        t0 = time.process_time()
        net = load_network_data(ring(N, distinct))
        t1 = time.process_time()
        cert = certify_network(net, monolithic=False)  # the compositional route alone (the monolithic: THEORY 10.3)
        t2 = time.process_time()
        best_load, best_cert = min(best_load, t1 - t0), min(best_cert, t2 - t1)
    return best_load, best_cert, cert


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="N <= 100 only")
    p.add_argument("--write", action="store_true", help="also write the block of benchmarks/NETWORK.md")
    args = p.parse_args()
    sizes = [n for n in SIZES if n <= 100] if args.quick else list(SIZES)
    measure(6, False, repeats=1)  # imports and first calls out of the clock
    load0 = os.getloadavg()
    out = Report()
    out("## Compositional certificate against the number of agents (benchmarks/bench_network.py)\n")
    out(f"- date: {dt.datetime.now().isoformat(timespec='seconds')}")
    out(f"- machine: {cpu_model()}, {os.cpu_count()} logical cores, "
        f"{platform.system()} {platform.release()}; python {platform.python_version()}")
    out(f"- load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    out("- CPU seconds, best of three, in one process; the ring of THEORY 10.4 (examples/ring_6.toml, count = N)\n")
    out("| N | templates | read spec [s] | certify [s] | certify per agent [ms] | Gamma nonzeros | max bound "
        "| verdict |")
    out("|---:|---:|---:|---:|---:|---:|---:|---|")
    for distinct in (False, True):
        for N in sizes:
            t_load, t_cert, cert = measure(N, distinct)
            peak = max(float(b.max()) for b in cert.state_bound) if cert.state_bound is not None else float("nan")
            out(f"| {N} | {cert.n_templates} | {t_load:.3f} | {t_cert:.3f} | {1e3 * t_cert / N:.2f} | "
                f"{cert.gamma_nnz} | {peak:.4f} | {'certified' if cert.passed else 'not certified'} |")
    load1 = os.getloadavg()
    out(f"\n- load average at end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    if args.write:
        path = write_block("bench_network", out.text())
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
