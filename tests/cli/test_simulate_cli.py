"""``spikecert simulate``: per-neuron thresholds, cases without a bound or an envelope,
the Zeno guard (exit 3 only when the certificate allows no such rate), memory limit."""

from __future__ import annotations

import dataclasses
import json
import re
import signal
from pathlib import Path

import pytest

import spikecert.certify as certify_package
import spikecert.simulate.simulator as simulator
from spikecert import __version__
from spikecert.cli import EXIT_FAIL, EXIT_INPUT, EXIT_OK, EXIT_STOPPED, main

# The commands' certify computed once per session and key (tests/conftest.py, memo_certify): these
# tests are about what the command does around the certificate.
pytestmark = pytest.mark.usefixtures("memo_certify")

CART_SPEC = Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum.toml"
PER_NEURON = "[[0.001, 0.002], [0.001, 0.0015]]"


def cart_variant(tmp_path: Path, name: str, thresholds: str, grid: str | None = None) -> Path:
    """The cart-pendulum example with other thresholds (and grid), horizon 1 s."""
    text = CART_SPEC.read_text(encoding="utf-8")
    text = re.sub(r"(?m)^thresholds = .*$", f"thresholds = {thresholds}", text)
    text = re.sub(r"(?m)^horizon = 10$", "horizon = 1", text).replace("window = [9, 10]", "window = [0.9, 1]")
    if grid is not None:
        text = re.sub(r"(?ms)^grid = .*?\]\n", f"grid = {grid}\n", text)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


# One initial condition, Delta = 1e-7: the loop spikes at about 1e6-3e6 spikes/s per neuron
# (above the default guard of 1e6), which its certificate allows (dwell ~1e-10 s).
FAST_GRID = "[-0.2, 0, 0.1, 0]"


@pytest.fixture(scope="module")
def specs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("specs")
    return dict(per_neuron=cart_variant(tmp, "per_neuron", f"[{PER_NEURON}, 1e-3]"),
                fast=cart_variant(tmp, "fast", "[1e-7]", grid=FAST_GRID))


def _tamper(monkeypatch, change):
    """Make ``spikecert simulate`` use a certificate edited by ``change(cert) -> cert`` (the
    command imports ``certify`` from spikecert.certify when it runs)."""
    real = certify_package.certify
    monkeypatch.setattr(certify_package, "certify", lambda *a, **k: change(real(*a, **k)))


def _bounds(cert, fn):
    return dataclasses.replace(cert, bounds=tuple(fn(b) for b in cert.bounds))


def test_per_neuron_thresholds_simulate_with_a_table_row(specs, capsys):
    code = main(["simulate", str(specs["per_neuron"]), "--max-ics", "2", "--horizon", "0.5", "--no-continuous"])
    out, err = capsys.readouterr()
    assert code == EXIT_OK, err
    assert out.splitlines()[0] == f"spikecert {__version__} simulate {specs['per_neuron']}"
    rows = [ln for ln in out.splitlines() if "0.0015]]" in ln or "[[0.001," in ln]
    assert rows, out
    assert re.search(r"│\s+0\.001 │\s+2 │", out)  # the scalar case's row
    assert "SOUND" in out and "Traceback" not in err


def test_per_neuron_json_names_the_case(specs, tmp_path):
    target = tmp_path / "sim.json"
    code = main(["simulate", str(specs["per_neuron"]), "--max-ics", "1", "--horizon", "0.2", "--no-continuous",
                 "--quiet", "--json", str(target)])
    assert code == EXIT_OK
    data = json.loads(target.read_text())
    assert [r["case"] for r in data["runs"]] == [f"Delta = {PER_NEURON}", "Delta = 0.001"]
    assert data["validation"]["status"] == "sound" and data["validation"]["sound"] is True


def test_a_case_the_certificate_has_no_bound_for_exits_2(specs, monkeypatch, capsys):
    _tamper(monkeypatch, lambda c: dataclasses.replace(c, bounds=tuple(b for b in c.bounds if b.delta is None)))
    code = main(["simulate", str(specs["per_neuron"]), "--max-ics", "1", "--horizon", "0.2", "--quiet"])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT
    assert f"Delta = {PER_NEURON} has no bound in the certificate (it has: continuous)" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_no_envelope_is_unvalidated_never_sound(specs, monkeypatch, capsys, tmp_path):
    reason = "the bounds LMI failed (Clarabel: solver failed)"
    _tamper(monkeypatch, lambda c: _bounds(c, lambda b: dataclasses.replace(
        b, envelope=None, details=dataclasses.replace(b.details, reason=reason))))
    target = tmp_path / "sim.json"
    code = main(["simulate", str(specs["per_neuron"]), "--max-ics", "1", "--horizon", "0.2",
                 "--json", str(target)])
    out, err = capsys.readouterr()
    assert code == EXIT_FAIL
    assert "SOUND:" not in out.replace("UNVALIDATED", "")
    assert "UNVALIDATED" in out and reason in out
    # one line for the cases sharing the reason, naming each of them
    assert f"not validated: continuous, Delta = {PER_NEURON}, Delta = 0.001: no certified envelope ({reason})" in err
    assert err.count("not validated") == 1
    data = json.loads(target.read_text())
    assert data["validation"]["status"] == "unvalidated" and data["validation"]["sound"] is False
    assert {u["case"] for u in data["validation"]["unvalidated"]} == {"continuous", f"Delta = {PER_NEURON}",
                                                                       "Delta = 0.001"}
    assert all(r["envelope_violations"] is None for r in data["runs"])


def test_certified_rate_above_the_default_guard_does_not_trip_it(specs, capsys, tmp_path):
    target = tmp_path / "fast.json"
    code = main(["simulate", str(specs["fast"]), "--horizon", "1e-4", "--no-continuous", "--quiet",
                 "--json", str(target)])
    err = capsys.readouterr().err
    assert code == EXIT_OK, err
    run = json.loads(target.read_text())["runs"][0]
    assert run["spike_rates"][0] > 1e6  # total rate; one neuron fires above 1e6 spikes/s
    assert min(v for row in run["min_interspike_measured"] for v in row if v != "inf") < 1e-6
    assert run["zeno_guard_rate"] >= 4 / max(max(r) for r in run["min_interspike_bound_from_t0"])
    assert run["status"] == "sound" and run["stopped_by_zeno_guard"] == []


def test_uncertified_rate_trips_the_guard_and_exits_3(specs, monkeypatch, capsys):
    _tamper(monkeypatch, lambda c: _bounds(c, lambda b: dataclasses.replace(
        b, dwell_time_from_t0=None)))
    code = main(["simulate", str(specs["fast"]), "--horizon", "1e-4", "--no-continuous", "--quiet"])
    err = capsys.readouterr().err
    assert code == EXIT_STOPPED
    assert re.search(r"simulation stopped: Zeno guard tripped at Delta = 1e-07, initial condition #0 "
                     r"\(x_p0 = \[-0\.2 +0\. +0\.1 +0\. *\]\): neuron \([12],[12]\) fired \d+ times by "
                     r"t = [0-9.e-]+ s \(mean rate [0-9.e+]+ spikes/s\), above the guard of 1e\+06", err), err
    assert "Traceback" not in err


def test_spiking_faster_than_the_certified_dwell_time_is_a_violation_not_a_stop(specs, monkeypatch, capsys):
    # A certificate claiming 0.1 s between spikes: the guard stays at its default, and
    # its trip is recorded as the dwell violation it is (exit 1), not a stop (exit 3).
    _tamper(monkeypatch, lambda c: _bounds(c, lambda b: dataclasses.replace(
        b, dwell_time_from_t0=[[0.1, 0.1], [0.1, 0.1]])))
    code = main(["simulate", str(specs["fast"]), "--horizon", "1e-4", "--no-continuous"])
    out, err = capsys.readouterr()
    assert code == EXIT_FAIL
    assert "UNSOUND" in out
    assert "dwell time violated (spiking faster than certified): Zeno guard tripped at Delta = 1e-07" in err


def test_a_grid_beyond_the_memory_limit_is_refused_before_starting(specs, monkeypatch, capsys):
    monkeypatch.setattr(simulator, "MEMORY_BUDGET_BYTES", 1000)
    code = main(["simulate", str(specs["per_neuron"]), "--horizon", "0.2", "--quiet"])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT
    assert re.search(r"simulation\.initial_conditions: 9 initial conditions need about [0-9.]+ MB of results, above "
                     r"the limit of 0\.000954 MB \(found 9\); expected at most \d+ initial conditions", err), err


# ----------------------------------------------------------------- a cold kernel cache (issue 13)

@pytest.fixture
def cold_kernels(monkeypatch):
    """The kernels' cache reported cold, progress shown, warmup replaced by a recorder of
    the thread it ran in (the real kernels then load or compile on first use as usual)."""
    import threading

    import spikecert._jit as jit
    import spikecert.cli._common as common
    import spikecert.simulate as simulate_package

    ran: list[str] = []
    monkeypatch.setattr(jit, "is_warm", lambda: False)
    monkeypatch.setattr(jit, "compile_estimate", lambda: (7.0, True))
    monkeypatch.setattr(common, "show_progress", lambda quiet: not quiet)
    monkeypatch.setattr(simulate_package, "warmup", lambda: ran.append(threading.current_thread().name) or 0.0)
    return ran


def test_a_cold_kernel_cache_is_announced_and_compiled(specs, cold_kernels, capsys):
    code = main(["simulate", str(specs["per_neuron"]), "--max-ics", "1", "--horizon", "0.2", "--no-continuous"])
    err = capsys.readouterr().err
    assert code == EXIT_OK, err
    assert "spikecert simulate: compiling simulation kernels, once, about 7 s; cached in " in err
    assert cold_kernels == ["MainThread"]  # not overlapped with certify (benchmarks/RESULTS.md, "First run")


def test_the_announcement_follows_the_progress_conventions(cold_kernels, monkeypatch, capsys):
    import spikecert._jit as jit
    from spikecert.cli._common import warm_kernels

    warm_kernels(True, "simulate")  # --quiet: compiled, not announced
    assert capsys.readouterr().err == "" and cold_kernels == ["MainThread"]
    monkeypatch.setattr(jit, "compile_estimate", lambda: (jit.DEFAULT_COMPILE_SECONDS, False))
    warm_kernels(False, "report")
    assert "spikecert report: compiling simulation kernels, once, about 20 s (not measured here yet)" \
        in capsys.readouterr().err
    monkeypatch.setattr(jit, "is_warm", lambda: True)  # warm: nothing said, nothing compiled
    warm_kernels(False, "simulate")
    assert capsys.readouterr().err == "" and len(cold_kernels) == 2


# --------------------------------------------------------------------------- refused combinations (issue 24.5)

SMALL = Path(__file__).resolve().parents[1] / "sweep" / "data" / "small_loop.toml"


def _no_work(*_args, **_kwargs):
    raise AssertionError("the work started before the options were checked")


def test_continuous_and_no_continuous_together_are_a_usage_error(cli, monkeypatch):
    monkeypatch.setattr("spikecert.spec.load_spec", _no_work)
    res = cli("simulate", SMALL, "--continuous", "--no-continuous")
    assert res.code == EXIT_INPUT and res.out == ""
    assert res.err.startswith("usage: spikecert simulate")
    assert "argument --no-continuous: not allowed with argument --continuous" in res.err


@pytest.mark.parametrize("extra", [["--certificate", "c.json"], ["--mat", "s.mat"], ["--horizon", "1"],
                                   ["--max-ics", "1"], ["--workers", "1"], ["--no-cache"], ["--no-continuous"],
                                   ["--continuous"]])
def test_replay_refuses_the_options_it_would_ignore(cli, monkeypatch, tmp_path, extra):
    monkeypatch.setattr("spikecert.spec.load_spec", _no_work)
    monkeypatch.chdir(tmp_path)
    res = cli("simulate", SMALL, "--replay", "f.json", *extra)
    assert res.code == EXIT_INPUT and res.err.count("\n") == 1, res.err
    assert res.err.startswith(f"spikecert simulate: error: {extra[0]}: cannot be combined with --replay; expected "
                              "--replay with --delta, --json, --quiet only")
    assert not list(tmp_path.iterdir())


def test_certificate_and_no_cache_together_are_refused(cli, monkeypatch):
    monkeypatch.setattr("spikecert.spec.load_spec", _no_work)
    res = cli("simulate", SMALL, "--certificate", "c.json", "--no-cache")
    assert res.code == EXIT_INPUT
    assert res.err.startswith("spikecert simulate: error: --no-cache: cannot be combined with --certificate")


# --------------------------------------------------------------------------- messages: once, with their cases


def test_a_reason_shared_by_every_case_is_said_once(cli, small_pendulum, failing_bound_lmi):
    """No envelope for any case, for the same reason: one 'not validated' line naming the
    cases (it was one line per case), and the reason once in the verdict."""
    res = cli("simulate", small_pendulum(), "--no-cache", "--horizon", "0.5", "--max-ics", "1", "--workers", "1")
    assert res.code == EXIT_FAIL
    lines = [line for line in res.err.splitlines() if "not validated" in line]
    assert len(lines) == 1, res.err
    assert "not validated: continuous, Delta = 0.001, Delta = 0.01, Delta = 0.1: no certified envelope (ISS-LMI " \
           "route:" in lines[0]
    verdict = " ".join(res.out[res.out.index("UNVALIDATED"):].split())
    assert verdict.count("Try another solver") == 1
    assert "for continuous, Delta = 0.001, Delta = 0.01, Delta = 0.1: no certified envelope" in verdict


def test_a_huge_conservatism_gets_its_note(cli, small_pendulum):
    """Initial conditions 1e-7 from the target never make a neuron fire: the window max is
    about 1e-9 against a certified limsup of about 5e-3, a conservatism near 1e6, which
    now gets a note (as one below 1 does) instead of standing unexplained."""
    spec = small_pendulum(thresholds="[0.001]", ics="[[1e-7, 0], [0, 1e-7]]")
    res = cli("simulate", spec, "--no-continuous", "--workers", "1")
    assert res.code == EXIT_OK, res.err
    text = " ".join(res.out.split())
    assert "note: conservatism > 1000 for 0.001 (" in text  # spikecert.simulate.study.LOOSE_CONSERVATISM
    cons = float(re.search(r"for 0\.001 \(([^)]+)\)", text).group(1))
    assert cons > 1e5
    assert "the ultimate bound is that many times the measured window max" in text


# ------------------------------------------------- absurd runs, SIGTERM and SIGINT (issue 24.4)

@pytest.fixture(scope="module")
def cart_certificate(tmp_path_factory):
    """The cart-pendulum example's certificate (``certify --json``), for ``--certificate``."""
    path = tmp_path_factory.mktemp("certificate") / "cart.json"
    assert main(["certify", str(CART_SPEC), "--json", str(path), "--quiet"]) in (EXIT_OK, EXIT_FAIL)
    return path


def test_an_absurd_horizon_is_refused_with_its_estimate_before_the_kernels_compile(cart_certificate, monkeypatch,
                                                                                   capsys, tmp_path):
    """Before the fix, --horizon 1e12 simulated for ever."""
    import spikecert.cli.simulate as command

    monkeypatch.setattr(command, "warm_kernels", lambda *a: pytest.fail("the kernels were warmed"))
    monkeypatch.setattr(simulator.K, "run_kernel", lambda *a: pytest.fail("the kernel ran"))
    target = tmp_path / "sim.json"
    code = main(["simulate", str(CART_SPEC), "--horizon", "1e12", "--certificate", str(cart_certificate),
                 "--json", str(target)])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT
    assert err.startswith("spikecert simulate: error: --max-work: the run is too long to start: about 9e15 "
                          "integrator steps and 8.6e15 spikes (horizon 1e12 s x 40 trajectories: 9 initial "
                          "conditions and a figure run, x 4 cases; "), err
    assert "expected at most 1e9 steps: shorten the run (--horizon, --max-ics) or raise the limit (--max-work N" \
        in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_max_work_sets_the_limit(cart_certificate, capsys):
    run = ["simulate", str(CART_SPEC), "--horizon", "0.5", "--max-ics", "1", "--certificate", str(cart_certificate),
           "--quiet"]
    assert main(run + ["--max-work", "500"]) == EXIT_INPUT
    assert re.search(r"about 9e2 integrator steps .*\(horizon 0\.5 s x 8 trajectories: 1 initial conditions "
                     r"and a figure run, x 4 cases; .*expected at most 500 steps", capsys.readouterr().err)
    assert main(run) == EXIT_OK  # the default limit
    assert main(run + ["--max-work", "inf"]) == EXIT_OK


@pytest.mark.parametrize("value", ["0", "-5", "nan"])
def test_max_work_must_be_a_positive_number(value, capsys):
    assert main(["simulate", str(CART_SPEC), "--max-work", value]) == EXIT_INPUT
    assert "spikecert simulate: error: --max-work: must be a positive number" in capsys.readouterr().err


def test_the_cli_default_limit_is_the_library_one():
    from spikecert.cli._common import DEFAULT_MAX_WORK
    from spikecert.simulate.cases import DEFAULT_MAX_WORK as LIBRARY

    assert DEFAULT_MAX_WORK == LIBRARY


# The program as `spikecert` runs it (main() without argv), SIGINT restored to Python's
# handler (a job started in the background by a shell inherits it ignored), announcing on
# stderr when its batch of trajectories starts.
LAUNCHER = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
import spikecert.simulate.simulator as simulator
run_parallel = simulator._run_parallel
def announced(*args, **kwargs):
    print("LAUNCHER: simulating", file=sys.stderr, flush=True)
    return run_parallel(*args, **kwargs)
simulator._run_parallel = announced
from spikecert.cli import main
sys.argv[0] = "spikecert"
sys.exit(main())
"""


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["SIGTERM", "SIGINT"])
def test_a_signal_ends_a_long_simulation_within_2_s_leaving_nothing(cart_certificate, tmp_path, signum, code):
    """Before the fix, SIGTERM left `simulate --horizon 1e12` running (its threads never
    came back from the kernel, which the main thread joined)."""
    import subprocess
    import sys
    import time

    from spikecert.simulate import warmup

    warmup()  # the kernels in their on-disk cache: the program loads them in a moment
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-c", LAUNCHER, "simulate", str(CART_SPEC), "--certificate", str(cart_certificate),
         "--horizon", "1e6", "--max-work", "inf", "--workers", "2", "--json", str(out / "sim.json")],
        stderr=subprocess.PIPE, text=True, cwd=out)
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        assert line.startswith("LAUNCHER: simulating"), line + proc.stderr.read()
        time.sleep(1.0)  # both threads deep in a trajectory of 1e6 s (hours)
        assert proc.poll() is None
        sent = time.monotonic()
        proc.send_signal(signum)
        assert proc.wait(timeout=30) == code
        assert time.monotonic() - sent < 2.0
    finally:
        proc.kill()
        proc.wait()
    assert list(out.iterdir()) == []  # no output, no temporary file
