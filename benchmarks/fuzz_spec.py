"""Offline spec fuzzing (issue 8, "Also"): N mutated specs through ``load_spec`` and, for a
sampled fraction of the inputs from small seeds, ``spikecert certify --quiet`` in-process.

    .venv/bin/python benchmarks/fuzz_spec.py --n 100000 --seed 1 --workers 2 --out build/fuzz
    .venv/bin/python benchmarks/fuzz_spec.py --n 100000 --seed 1 --write   # also its block of RESULTS.md

Prints counts per outcome (stage, exit code, problem) and the wall time, and saves every
input that broke the contract (an exception other than SpecError from the loader, exit 4
or a traceback from the CLI, a timeout, a multi-line error, exit 0 with an unsound
certificate) under OUT/failures/<cause>/, with its traceback.  Input i is reproducible:
``--replay I --seed S`` regenerates and judges it alone.  The engine is tests/fuzz/specfuzz.py
(shared with the suite's hypothesis test).
"""

from __future__ import annotations

import argparse
import collections
import datetime as dt
import hashlib
import json
import multiprocessing as mp
import os
import random
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fuzz"))

import specfuzz  # noqa: E402 (found through the sys.path entry above: the engine lives with the tests)
from _markers import Report, write_block  # noqa: E402 (benchmarks/ is this script's directory)

_SEEDS: list[specfuzz.Seed] = []


def _init(memory_gb: float) -> None:
    """Worker start: a memory limit (a runaway input gets MemoryError, not the machine).
    The corpus was read once in the parent before forking, so every worker fuzzes the same one."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if memory_gb:
        limit = int(memory_gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def make_input(seed: int, i: int, certify_fraction: float) -> tuple[specfuzz.Seed, str, str, bool, float | None]:
    rnd = random.Random(f"{seed}:{i}")
    s = rnd.choice(_SEEDS)
    suffix, text = specfuzz.mutate(rnd, s)
    certify = s.small and rnd.random() < certify_fraction
    delta = rnd.choice([None, 0.01, 0.1, 1.0, 1e-6]) if certify else None
    return s, suffix, text, certify, delta


def run_chunk(args: tuple) -> tuple[collections.Counter, list[dict], collections.Counter]:
    seed, start, stop, fraction, timeout = args
    counts: collections.Counter = collections.Counter()
    noise: collections.Counter = collections.Counter()
    failures = []
    with tempfile.TemporaryDirectory(prefix="spikecert-fuzz-") as tmp:
        for i in range(start, stop):
            try:
                s, suffix, text, certify, delta = make_input(seed, i, fraction)
            except Exception:  # noqa: BLE001 - a bug of the fuzzer, not of spikecert: counted, never fatal
                counts[("mutate", None, "fuzzer error (input not generated)")] += 1
                continue
            path = Path(tmp) / f"input{i}{suffix}"
            path.write_text(text, encoding="utf-8", errors="surrogatepass")
            try:
                o = specfuzz.judge(path, certify=certify, delta=delta, timeout=timeout)
            except MemoryError:
                o = specfuzz.Outcome("load", None, problem="MemoryError (outside the judge)")
            counts[(o.stage, o.code, o.problem)] += 1
            if "stderr_noise" in o.extra:
                noise[o.extra["stderr_noise"][:120]] += 1
            if not o.ok:
                failures.append({"index": i, "seed_spec": s.name, "suffix": suffix, "text": text, "delta": delta,
                                 "signature": specfuzz.signature(o), "stage": o.stage, "code": o.code,
                                 "problem": o.problem, "detail": o.detail[-4000:], "stderr": o.stderr[-2000:]})
            path.unlink(missing_ok=True)
    return counts, failures, noise


def _save(out: Path, failures: list[dict], limit: int | None) -> None:
    """Each failing input and its traceback under OUT/failures/<hash of its cause>/."""
    for f in failures[:limit]:
        folder = out / "failures" / hashlib.sha1(f["signature"].encode()).hexdigest()[:10]
        folder.mkdir(exist_ok=True)
        (folder / "SIGNATURE.txt").write_text(f["signature"] + "\n", encoding="utf-8")
        (folder / f"input{f['index']}{f['suffix']}").write_text(f["text"], encoding="utf-8", errors="surrogatepass")
        (folder / f"input{f['index']}.txt").write_text(json.dumps({k: v for k, v in f.items() if k != "text"},
                                                                  indent=1), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="number of inputs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--certify-fraction", type=float, default=0.05,
                    help="fraction of inputs from small seeds also run through certify")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per input and stage")
    ap.add_argument("--memory-gb", type=float, default=4.0, help="address-space limit per worker (0: none)")
    ap.add_argument("--chunk", type=int, default=500)
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "fuzz")
    ap.add_argument("--replay", type=int, metavar="I", help="regenerate and judge input I only")
    ap.add_argument("--write", action="store_true",
                    help="replace this script's block of benchmarks/RESULTS.md (benchmarks/_markers.py)")
    args = ap.parse_args(argv)
    _SEEDS[:] = specfuzz.corpus()

    if args.replay is not None:
        _init(0)
        s, suffix, text, _, delta = make_input(args.seed, args.replay, args.certify_fraction)
        path = Path(tempfile.mkdtemp()) / f"input{args.replay}{suffix}"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        o = specfuzz.judge(path, certify=True, delta=delta, timeout=args.timeout)
        print(f"seed spec {s.name}; input {path}\n{text[:2000]}\n-> {o.stage} exit {o.code} {o.problem or 'ok'}")
        print(o.detail or o.stderr)
        return 0 if o.ok else 1

    chunks = [(args.seed, a, min(a + args.chunk, args.n), args.certify_fraction, args.timeout)
              for a in range(0, args.n, args.chunk)]
    t0 = time.perf_counter()
    counts: collections.Counter = collections.Counter()
    noise: collections.Counter = collections.Counter()
    failures: list[dict] = []
    ctx = mp.get_context("fork")
    out = args.out
    (out / "failures").mkdir(parents=True, exist_ok=True)
    with ctx.Pool(args.workers, initializer=_init, initargs=(args.memory_gb,), maxtasksperchild=4) as pool:
        for done, (c, f, nz) in enumerate(pool.imap_unordered(run_chunk, chunks), 1):
            counts.update(c)
            noise.update(nz)
            failures.extend(f)
            _save(out, f, limit=None)  # as they come: a crash of the driver loses nothing
            print(f"\r{min(done * args.chunk, args.n)}/{args.n} inputs, {len(failures)} failures, "
                  f"{time.perf_counter() - t0:.0f} s", end="", file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    print(file=sys.stderr)

    by_sig: dict[str, list[dict]] = collections.defaultdict(list)
    for f in failures:
        by_sig[f["signature"]].append(f)
    by_code: collections.Counter = collections.Counter()
    for (stage, code, problem), n in counts.items():
        by_code["load ok (not certified)" if stage == "load" and code == 0 and problem is None
                else f"exit {code}" if code is not None else f"{stage}: {problem}"] += n
    summary = {"n": args.n, "seed": args.seed, "seeds": [x.name for x in _SEEDS], "workers": args.workers,
               "certify_fraction": args.certify_fraction, "wall_time_s": round(wall, 1),
               "cli_runs": sum(n for (stage, _, _), n in counts.items() if stage == "certify"),
               "by_exit": dict(by_code),
               "outcomes": [{"stage": s, "code": c, "problem": p, "count": n} for (s, c, p), n in counts.most_common()],
               "failures": {sig: len(items) for sig, items in by_sig.items()},
               "stderr_noise": dict(noise.most_common(20))}
    (out / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    report = Report()
    report(f"{args.n} inputs from {len(_SEEDS)} seed specs, seed {args.seed}, {args.workers} workers: "
           f"{wall:.1f} s wall, "
           f"{summary['cli_runs']} CLI runs (certify, or the CLI on a refused spec)")
    for k, n in by_code.most_common():
        report(f"  {n:7d}  {k}")
    report("outcomes (stage, exit code, problem):")
    for (s, c, p), n in counts.most_common():
        report(f"  {n:7d}  {s:8s} {c!s:5s} {p or 'ok'}")
    report(f"contract broken by {len(failures)} inputs, {len(by_sig)} causes (saved in {out / 'failures'}):")
    for sig, items in sorted(by_sig.items(), key=lambda kv: -len(kv[1])):
        report(f"  {len(items):6d}  {sig}")
    if noise:
        report("stderr noise on exit 0/1 (not a contract failure):")
        for line, n in noise.most_common(10):
            report(f"  {n:6d}  {line}")
    if args.write:
        write_block("fuzz_spec", "\n".join([
            "## Spec fuzzing (benchmarks/fuzz_spec.py)", "",
            f"`.venv/bin/python {' '.join(sys.argv)}`, {dt.datetime.now().isoformat(timespec='seconds')}, "
            f"{os.cpu_count()} logical cores, load average {os.getloadavg()[0]:.2f} at the end:", "",
            "```text", report.text(), "```"]))
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
