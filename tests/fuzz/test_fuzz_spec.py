"""Fuzzing of the spec loader and of certify's acceptance logic (issue 8, "Also").

Seeds: the bundled examples (examples/, failing/, broken/) and tests/fuzz/corpus/ (small
specs of our own and the issue's loops).  Random edits of keys, values, expressions,
shapes and the TOML text (tests/fuzz/specfuzz.py) must give exit 0, 1 or 2 with a
one-line message, never a traceback or exit 4, and exit 0 only with finite bounds.

The suite runs a few thousand loader-level inputs and a few hundred small certify runs
(derandomized: the same inputs every run); benchmarks/fuzz_spec.py runs 10^5 offline.
"""

from __future__ import annotations

import random

import pytest
import specfuzz
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from specfiles import single_loop
from tiers import examples

SEEDS = specfuzz.corpus()
SMALL = [s for s in SEEDS if s.small]


def fuzz(max_examples: int) -> settings:
    return settings(max_examples=examples(max_examples), deadline=None, derandomize=True, database=None,
                    print_blob=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def write(workdir, suffix: str, text: str):
    path = workdir / f"input{suffix}"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    return path


def explain(o: specfuzz.Outcome, text: str) -> str:
    return f"{specfuzz.signature(o)}\n--- input ---\n{text[:3000]}\n--- detail ---\n{o.detail[-3000:]}"


def test_corpus_has_every_bundled_example_and_the_small_seeds():
    names = {s.name for s in SEEDS}
    examples = {p.stem for p in single_loop(specfuzz.EXAMPLES.glob("*.toml"))} | \
        {p.stem for p in single_loop(specfuzz.EXAMPLES.glob("*/*.toml"))}
    assert examples <= names
    assert specfuzz.SMALL - {s.name for s in SMALL} <= {s.name for s in SEEDS if s.xfail}
    assert len(SMALL) >= 10


def _seed_param(seed: specfuzz.Seed):
    marks = []
    if seed.xfail:
        marks.append(pytest.mark.xfail(reason=seed.xfail, strict=False))
    if not seed.small and seed.xfail is None:
        marks.append(pytest.mark.slow)  # the full examples take seconds each
    return pytest.param(seed, id=seed.name, marks=marks)


@pytest.mark.parametrize("seed", [_seed_param(s) for s in SEEDS])
def test_every_seed_keeps_the_contract(workdir, seed):
    path = write(workdir, ".toml", seed.text)
    o = specfuzz.judge(path, certify=True, delta=seed.delta, timeout=5 if seed.xfail else 60)
    assert o.ok, explain(o, seed.text)


@fuzz(2000)
@given(seed=st.sampled_from(SEEDS), rnd=st.randoms(use_true_random=False))
def test_loader_fuzz(workdir, seed, rnd):
    suffix, text = specfuzz.mutate(rnd, seed)
    o = specfuzz.judge(write(workdir, suffix, text), certify=False, timeout=20)
    assert o.ok, explain(o, text)


def _certify_one(workdir, seed, rnd, delta):
    suffix, text = specfuzz.mutate(rnd, seed)
    o = specfuzz.judge(write(workdir, suffix, text), certify=True, delta=delta or seed.delta, timeout=60)
    if not o.ok and specfuzz.known_open(o):
        return  # an open defect of certify/*, recorded as an xfail seed in tests/fuzz/corpus/
    assert o.ok, explain(o, text)


@fuzz(40)
@given(seed=st.sampled_from(SMALL), rnd=st.randoms(use_true_random=False),
       delta=st.sampled_from([0.01, 0.1, 1.0]))
def test_certify_fuzz_quick(workdir, seed, rnd, delta):
    _certify_one(workdir, seed, rnd, delta)


@pytest.mark.campaign
@fuzz(200)
@given(seed=st.sampled_from(SMALL), rnd=st.randoms(use_true_random=False),
       delta=st.sampled_from([None, 0.01, 0.1, 1.0, 1e-6]))
def test_certify_fuzz(workdir, seed, rnd, delta):
    _certify_one(workdir, seed, rnd, delta)


def test_judge_flags_what_the_contract_forbids(workdir):
    """The judge itself: an internal error, a multi-line message and an unsound exit 0 are caught."""
    ok = specfuzz.Outcome("certify", 0)
    assert ok.ok
    cert = {"certified": True, "checks": [], "bounds": [{"delta": 0.1, "ultimate_bound_xp": "inf"}]}
    assert "ultimate bound 'inf'" in specfuzz._acceptance_problem(cert)
    cert["bounds"][0] = {"delta": 0.1, "ultimate_bound_xp": 1.0, "envelope": {"c": 1.0, "b": float("nan")}}
    assert "envelope b" in specfuzz._acceptance_problem(cert)
    cert = {"certified": True, "checks": [{"id": "x", "status": "fail"}], "bounds": []}
    assert "failed checks" in specfuzz._acceptance_problem(cert)
    # a TOML parse error is refused in one line with exit 2
    o = specfuzz.judge(write(workdir, ".toml", "version = [1"), certify=False)
    assert o.ok and o.code == 2
    rnd = random.Random(0)
    assert all(specfuzz.typo(rnd, "threshold") != "threshold" for _ in range(50))
