"""CPU time of ``certify``, its semidefinite programs, and its growth with the loop's size (issue 28).

Run from the repository root::

    .venv/bin/python benchmarks/bench_certify.py              # examples and chains of 8, 16, 32 states
    .venv/bin/python benchmarks/bench_certify.py --sizes 8 16 # a smaller set, to try the script
    .venv/bin/python benchmarks/bench_certify.py --sizes 8 16 32 64 --write   # also its block of RESULTS.md

Each measurement is ``certify`` of one spec in a fresh interpreter (imports included, as
``spikecert certify SPEC --no-cache`` runs it), which reports its own CPU time (user +
system, ``resource.getrusage``), its wall time, the number of SDP solves (every call of
``LMIProblem._attempt``: the decay-rate searches, the transient and the invariance solves)
and the CPU time inside them, and the import time of ``spikecert.spec`` (which loads
scipy.signal only when a placement runs).  The specs: the reference example
(``examples/single_link_manipulator.toml``), the cart-pole (``examples/cart_pendulum.toml``)
and :func:`chain_spec` for each ``--sizes`` n.

The chain (:func:`chain_spec`): a stable cascade of n - 2 plant states
(x_1' = -x_1 + u + 0.1 sin(x_1) ... , x_i' = x_(i-1) - x_i), two measured outputs (x_1 and the
last state) through a two-state decoder, static output feedback u = -0.1 (y_hat_1 + y_hat_2)
and a Lipschitz nonlinearity 0.1 sin(x_1) (Lipschitz constant 0.1) into the first state: the
closed loop has n states and its bound LMI one n x n P.  Two sinusoidal noises and one
threshold.  A chain that has not finished after ``--timeout`` seconds is reported as such.

The machine may be shared: the load average is printed before and after each spec; read
the CPU times.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _markers import Report, write_block  # benchmarks/ is this script's directory
from bench_simulate import cpu_model

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = (("reference example", "examples/single_link_manipulator.toml", 2.0),
            ("cart-pole", "examples/cart_pendulum.toml", 0.7))
#: Targets of issue 28 for the chains: n -> CPU seconds.
CHAIN_TARGETS = {32: 10.0}

#: What runs in the fresh interpreter: certify SPEC, counting and timing the SDP solves.
PROBE = r"""
import json, resource, sys, time
t_wall = time.perf_counter()
t_imp = time.process_time()
import spikecert.spec
imports = time.process_time() - t_imp
import spikecert.certify.lmi as L
solves = dict(n=0, cpu=0.0)
real = L.LMIProblem._attempt
def counted(self, *args, **kwargs):
    t = time.process_time()
    try:
        return real(self, *args, **kwargs)
    finally:
        solves["n"] += 1
        solves["cpu"] += time.process_time() - t
L.LMIProblem._attempt = counted
from spikecert.certify import certify
cert = certify(sys.argv[1])
use = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps(dict(cpu=use.ru_utime + use.ru_stime, wall=time.perf_counter() - t_wall, solves=solves["n"],
                      solve_cpu=solves["cpu"], spec_import=imports, certified=bool(cert.certified),
                      ultimate=[b.ultimate_bound_xp for b in cert.bounds])))
"""


def chain_spec(n: int) -> str:
    """The spec of the chain with n closed-loop states (n - 2 plant states, 2 decoder states)."""
    if n < 4:
        raise ValueError(f"a chain needs at least 4 states (2 plant, 2 decoder), got {n}")
    m = n - 2
    rows = []
    for i in range(m):
        row = ["0"] * m
        row[i] = "-1"
        if i:
            row[i - 1] = "1"
        rows.append("[" + ", ".join(row) + "]")
    e1 = ["1"] + ["0"] * (m - 1)
    last = ["0"] * (m - 1) + ["1"]
    col = lambda v: "[" + ", ".join(f"[{x}]" for x in v) + "]"  # noqa: E731
    grid = ", ".join(["{ start = -0.5, stop = 0.5, num = 2, endpoint = true }"] + ["0"] * (m - 1))
    return f"""# A stable cascade of {m} plant states, 2 measured outputs, a Lipschitz nonlinearity
# (benchmarks/bench_certify.py)
version = 1
name = "chain of {n} closed-loop states"

[plant]
A = [{", ".join(rows)}]
B = {col(e1)}
C = [[{", ".join(e1)}], [{", ".join(last)}]]

[plant.nonlinearity]
offset = [{", ".join(["0"] * m)}]
G = {col(e1)}
H = [[{", ".join(e1)}]]
phi = ["0.1*sin(z)"]
lipschitz = [0.1]

[encoder]
amplitude_ratio = 1

[decoder]
A = [[-10, 0], [0, -12]]
B = [[10, 0], [0, 12]]
C = [[1, 0], [0, 1]]

[controller]
type = "lti"
D = [[-0.1, -0.1]]

[noise]
signals = ["0.01*sin(3*t)", "0.01*cos(5*t)"]

[analysis]
thresholds = [0.01]

[simulation]
horizon = 10
window = [9, 10]
grid = [{grid}]
"""


def measure(spec: Path, timeout: float) -> dict | None:
    """The probe's figures for ``spec`` in a fresh interpreter, or None after ``timeout`` s."""
    environ = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", ""))
                                                            if p))
    try:
        res = subprocess.run([sys.executable, "-c", PROBE, str(spec)], env=environ, cwd=ROOT, capture_output=True,
                             text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    if res.returncode:
        raise RuntimeError(f"certify {spec} failed:\n{res.stderr}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[8, 16, 32], help="chain sizes n (default 8 16 32)")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds before a chain is given up (900)")
    parser.add_argument("--write", action="store_true", help="also write the block of benchmarks/RESULTS.md")
    args = parser.parse_args(argv)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    out = Report()
    out("## certify: CPU time, SDP solves and growth (benchmarks/bench_certify.py)")
    out()
    out(f"Run {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC on {cpu_model()} ({os.cpu_count()} CPUs), "
        f"code of {commit}; load average at the start: {load()}. Each row: certify in a fresh interpreter "
        "(imports included), CPU = user + system of that process.")
    out()
    out("| spec | CPU (s) | wall (s) | SDP solves | CPU in the solves (s) | import spikecert.spec (CPU s) | "
        "target CPU (s) | load after |")
    out("|---|---:|---:|---:|---:|---:|---:|---|")
    rows: dict[int, dict] = {}
    for title, rel, target in EXAMPLES:
        r = measure(ROOT / rel, args.timeout)
        assert r is not None, f"{rel} did not finish in {args.timeout} s"
        out(f"| {title} (`{rel}`) | {r['cpu']:.2f} | {r['wall']:.2f} | {r['solves']} | {r['solve_cpu']:.2f} | "
            f"{r['spec_import']:.2f} | {target:g} | {load()} |")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            spec = Path(tmp) / f"chain{n}.toml"
            spec.write_text(chain_spec(n), encoding="utf-8")
            t0 = time.perf_counter()
            r = measure(spec, args.timeout)
            target = CHAIN_TARGETS.get(n)
            tgt = "-" if target is None else f"{target:g}"
            if r is None:
                out(f"| chain, n = {n} | not finished after {time.perf_counter() - t0:.0f} s wall | | | | | {tgt} | "
                    f"{load()} |")
                continue
            rows[n] = r
            verdict = "" if r["certified"] else " (not certified)"
            out(f"| chain, n = {n}{verdict} | {r['cpu']:.2f} | {r['wall']:.2f} | {r['solves']} | "
                f"{r['solve_cpu']:.2f} | {r['spec_import']:.2f} | {tgt} | {load()} |")
    sizes = sorted(rows)
    if len(sizes) > 1:
        out()
        out("Growth of the chain's CPU time in the solves, t(n2) / t(n1) = (n2 / n1)^k:")
        out()
        for a, b in zip(sizes, sizes[1:]):
            ta, tb = rows[a]["solve_cpu"], rows[b]["solve_cpu"]
            k = math.log(tb / ta) / math.log(b / a) if ta > 0 and tb > 0 else float("nan")
            out(f"- n = {a} -> {b}: {ta:.2f} -> {tb:.2f} CPU-s in {rows[a]['solves']} and {rows[b]['solves']} "
                f"solves, k = {k:.2f}")
    out()
    out(f"Load average at the end: {load()}")
    if args.write:
        write_block("bench_certify", out.text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
