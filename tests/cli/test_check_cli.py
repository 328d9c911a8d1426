"""``spikecert check`` as a command: what tests/ci (test_ci_check.py and friends) does not cover.
Its help; option errors that exit 2 before anything is certified or written; an empty
selection; exit 0 with ``--quiet`` silent; a simulation that stops inside ``--validate``
is a validation failure (exit 1; check never exits 3); an internal error outside the
per-spec loop and its precedence over bad input (exit 4)."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

import spikecert.ci.runner as runner
from spikecert import __version__
from spikecert.errors import SimulationError, SpecError

PASSING = """\
version = 1
name = "first-order loop"

[plant]
A = [[1]]
B = [[1]]
C = [[1]]

[encoder]
amplitude_ratio = 1
initial_potential = 0

[decoder]
A = [[-20]]
B = [[20]]
C = [[1]]

[controller]
type = "observer"
state_poles = [-3, -4]
observer_poles = [-6, -7]

[noise]
signals = ["0.01*sin(2*pi*5*t)"]

[analysis]
thresholds = [0.01]

[simulation]
horizon = 1
window = [0.9, 1]
initial_conditions = [[0.1], [-0.1]]
"""
# The same loop with a state pole at +4: not certified (iss_lmi, small_gain), found in milliseconds.
FAILING = PASSING.replace('name = "first-order loop"', 'name = "unstable design"').replace("[-3, -4]", "[-3, 4]")
BROKEN = 'version = 1\nname = "broken"\n[plant]\nA = [[1, 2]]\n'  # plant.B missing

_CERTIFICATES: dict = {}


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture
def specs(tmp_path) -> dict[str, Path]:
    return {name: write(tmp_path / "specs" / f"{name}.toml", text)
            for name, text in (("passing", PASSING), ("failing", FAILING), ("broken", BROKEN))}


@pytest.fixture
def cached_certify(monkeypatch):
    """The runner's certify, computed once per spec content for this module (the passing spec takes
    seconds; these tests are about the command around it)."""
    real = runner.certify

    def certify(study, **kwargs):
        if study.sha256 not in _CERTIFICATES:
            _CERTIFICATES[study.sha256] = real(study, **kwargs)
        return _CERTIFICATES[study.sha256]

    monkeypatch.setattr(runner, "certify", certify)


# --------------------------------------------------------------------------- help


def test_help_describes_the_selection_and_the_exit_codes(cli):
    res = cli("check", "--help")
    assert res.code == 0
    text = " ".join(res.out.split())
    assert "directories are searched recursively for *.toml, hidden directories skipped" in text
    assert "Exit codes: 0: all certified (no regression with --baseline, validated with --validate); 1: some " \
           "spec not certified, with vacuous bounds, regressed or not validated; 2: some " \
           "spec could not be checked (bad input), or a bad option; 4: spikecert failed on some spec (an internal " \
           "error: a bug to report). 4 wins over 2, 2 over 1; every spec is still checked and reported." in text
    assert "(default 2, or the spec's if shorter)" in text  # the --validate horizon
    assert "(default 3)" in text and "(default 0.1 = 10%)" in text


def test_help_documents_exit_4(cli):
    """Exit 4 (an internal error, docs/ci.md) and its precedence over 2; never 3 (a stopped
    simulation fails the validation: exit 1, test_a_simulation_that_stops_during_validate...)."""
    text = " ".join(cli("check", "--help").out.split())
    exits = text.split("Exit codes: ", 1)[1]
    assert "4: spikecert failed on some spec (an internal error: a bug to report)" in exits
    assert "4 wins over 2, 2 over 1" in exits
    assert re.findall(r"(?:^|; )(\d): ", exits) == ["0", "1", "2", "4"]


# --------------------------------------------------------------------------- exit 2 before any work


@pytest.mark.parametrize(("options", "message"), [
    (["--validate-horizon", "0"], "spikecert check: error: --validate-horizon: must be positive (found 0.0)"),
    (["--validate-horizon", "-1"], "spikecert check: error: --validate-horizon: must be positive (found -1.0)"),
    (["--validate-horizon", "nan"], "spikecert check: error: --validate-horizon: must be positive (found nan)"),
    (["--validate-horizon", "inf"], "spikecert check: error: --validate-horizon: must be positive (found inf)"),
    (["--validate-initial", "0"], "spikecert check: error: --validate-initial: must be >= 1 (found 0)"),
    (["--max-regression", "inf"], "spikecert check: error: --max-regression: must be a finite number >= 0 "
                                  "(found inf); expected a relative allowance such as 0.1 (= 10 %)"),
    (["--max-regression", "nan"], "spikecert check: error: --max-regression: must be a finite number >= 0 "
                                  "(found nan); expected a relative allowance such as 0.1 (= 10 %)"),
    (["--max-work", "1e9"], "spikecert check: error: --max-work: applies to --validate only; expected --validate "
                            "--max-work N"),
    (["--validate", "--max-work", "-1"], "spikecert check: error: --max-work: must be a positive number (found "
                                         "-1.0); expected a number of integrator steps such as 1e10, or inf for no "
                                         "limit"),
])
def test_bad_option_values_exit_2_before_anything_is_written(cli, specs, tmp_path, monkeypatch, options, message):
    monkeypatch.setattr(runner, "certify", lambda *a, **k: pytest.fail("certified despite a bad option"))
    junit, report = tmp_path / "j.xml", tmp_path / "r.json"
    res = cli("check", specs["failing"], "--junit", junit, "--json", report, *options)
    assert res.code == 2
    assert res.err == message + "\n" and res.out == ""
    assert not junit.exists() and not report.exists()


@pytest.mark.parametrize("option", ["--validate-initial", "--validate-horizon", "--max-regression"])
def test_non_numeric_option_values_are_usage_errors(cli, specs, option):
    res = cli("check", specs["failing"], option, "abc")
    assert res.code == 2
    assert f"argument {option}: invalid" in res.err and "'abc'" in res.err


def test_write_baseline_onto_a_file_exits_2(cli, specs, short_tmp_path):
    target = write(short_tmp_path / "baseline", "a file, not a directory")
    res = cli("check", specs["failing"], "--write-baseline", target)
    assert res.code == 2
    assert res.err == f"spikecert check: error: --write-baseline: exists and is not a directory (found '{target}')\n"
    assert target.read_text(encoding="utf-8") == "a file, not a directory"


@pytest.mark.parametrize("option", ["--json", "--junit"])
def test_report_into_a_missing_directory_exits_2(cli, specs, tmp_path, option):
    res = cli("check", specs["failing"], option, tmp_path / "no" / "such" / "out")
    assert res.code == 2
    assert f"{option}: is in a directory that does not exist" in res.err


def test_a_directory_without_specs_exits_2(cli, tmp_path):
    empty = tmp_path / "designs"
    write(empty / ".hidden" / "skipped.toml", PASSING)  # hidden directories are not searched
    write(empty / "notes.txt", "not a spec")
    res = cli("check", empty)
    assert res.code == 2 and res.out == ""
    assert res.err == (f"spikecert check: error: {empty}: no *.toml spec found; "
                       "expected spec files, or directories containing *.toml specs\n")


# --------------------------------------------------------------------------- exit 0 and 1


def test_passing_spec_exits_0_and_quiet_prints_nothing(cli, specs, tmp_path, cached_certify):
    report = tmp_path / "report.json"
    res = cli("check", specs["passing"], "--quiet", "--json", report)
    assert res.code == 0
    assert res.out == "" and res.err == ""
    summary = json.loads(report.read_text())["summary"]
    assert {k: summary[k] for k in ("specs", "passed", "failed", "errors", "exit_code")} == \
        dict(specs=1, passed=1, failed=0, errors=0, exit_code=0)


def test_the_same_spec_named_twice_is_checked_once(cli, tmp_path):
    spec = write(tmp_path / "only" / "failing.toml", FAILING)
    res = cli("check", spec, spec, spec.parent, tmp_path / "only" / ".." / "only" / "failing.toml")
    assert res.code == 1
    # the first line names the version and the specs as given
    assert res.out.splitlines()[0] == " ".join(["spikecert", __version__, "check", str(spec), str(spec),
                                                 str(spec.parent), str(tmp_path / "only" / ".." / "only" /
                                                                       "failing.toml")])
    assert [ln.split()[0] for ln in res.out.splitlines()[1:-1]] == ["FAIL"]
    assert res.out.splitlines()[-1].startswith("spikecert check: 1 spec: 0 passed, 1 failed, 0 errors in ")


def test_a_simulation_that_stops_during_validate_is_exit_1_not_3(cli, specs, monkeypatch, cached_certify):
    """Exit 3 (simulation stopped) is `simulate`'s; for check a stop is a failed validation
    of that threshold (spikecert/ci/validation.py), so the gate says "fail", exit 1."""
    import spikecert.simulate.study as study  # validate runs each case through study.run_case

    def stop(*args, **kwargs):
        raise SimulationError("Zeno guard: neuron (0, 1) fired 2000001 times in 1 s")

    monkeypatch.setattr(study, "simulate_batch", stop)
    res = cli("check", specs["passing"], "--validate", "--validate-horizon", "0.5")
    assert res.code == 1
    line = next(ln for ln in res.out.splitlines() if ln.startswith("FAIL"))
    assert "validation failed: continuous, Delta = 0.01" in line
    assert "simulation stopped: Zeno guard: neuron (0, 1) fired 2000001 times in 1 s" in res.out
    assert "(exit 1)" in res.out.splitlines()[-1]


# --------------------------------------------------------------------------- exit 4


def test_an_internal_error_after_checking_exits_4_and_writes_no_report(cli, specs, tmp_path, monkeypatch):
    import spikecert.ci.junit as junit

    def boom(outcomes):
        raise KeyError("testsuite")

    monkeypatch.setattr(junit, "junit_xml", boom)
    monkeypatch.delenv("SPIKECERT_TRACEBACK", raising=False)
    target = tmp_path / "junit.xml"
    res = cli("check", specs["failing"], "--junit", target)
    assert res.code == 4
    lines = res.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("spikecert check: internal error (KeyError: 'testsuite') while "
                                                   "processing [")
    assert "bug in spikecert" in lines[0] and "Traceback" not in res.err
    assert not target.exists() and not list(tmp_path.glob(".junit.xml.*"))


def test_an_internal_error_on_one_spec_wins_over_bad_input_on_another(cli, specs, monkeypatch):
    real = runner.certify

    def certify(study, **kwargs):
        if study.name == "unstable design":
            raise ZeroDivisionError("synthetic")
        return real(study, **kwargs)

    monkeypatch.setattr(runner, "certify", certify)
    res = cli("check", specs["failing"], specs["broken"])
    assert res.code == 4  # 4 over 2 (docs/ci.md)
    errors = [ln for ln in res.out.splitlines() if ln.startswith("ERROR")]
    assert len(errors) == 2
    assert any("internal error ZeroDivisionError: synthetic" in ln for ln in errors)
    assert any("plant.B: is missing" in ln for ln in errors)
    assert res.out.splitlines()[-1].endswith("(exit 4)")



# --------------------------------------------------------------------------- --jobs N


def _without_times(value):
    """A check JSON report with every wall time removed (the one field --jobs may change)."""
    if isinstance(value, dict):
        return {k: _without_times(v) for k, v in value.items() if k != "wall_time_s"}
    if isinstance(value, list):
        return [_without_times(v) for v in value]
    return value


def _timeless(text: str) -> str:
    """Lines or JUnit XML with every duration and timestamp replaced by T."""
    text = re.sub(r'(time|timestamp)="[^"]*"', r'\1="T"', text)
    return re.sub(r"\d+\.\d+ s\b", "T s", text)


def test_jobs_2_gives_the_lines_reports_baselines_and_exit_code_of_jobs_1(cli, specs, tmp_path, monkeypatch):
    """Four specs (certified, not certified twice, not loadable) on two processes: the same
    lines in the same (discovery) order, the same JSON report and JUnit XML but for the times,
    the same baselines and exit code, as checking them one after the other here."""
    from concurrent.futures import ProcessPoolExecutor

    pools = []

    class Spy(ProcessPoolExecutor):  # the real pool, counted: --jobs 2 really runs in processes
        def __init__(self, max_workers, **kwargs):
            pools.append(max_workers)
            super().__init__(max_workers, **kwargs)

    monkeypatch.setattr("spikecert._workers.ProcessPoolExecutor", Spy)
    write(tmp_path / "specs" / "another_failing.toml", FAILING.replace("unstable design", "unstable too"))
    runs = {}
    out = tmp_path / "out"  # the same paths for both runs: they are in the lines
    for jobs in (1, 2):
        out.mkdir()
        res = cli("check", specs["passing"].parent, "--jobs", jobs, "--json", out / "r.json",
                  "--junit", out / "j.xml", "--write-baseline", out / "baseline")
        baselines = {p.relative_to(out / "baseline").as_posix(): p.read_text()
                     for p in sorted((out / "baseline").rglob("*.json"))}
        runs[jobs] = (res.code, _timeless(res.out), _without_times(json.loads((out / "r.json").read_text())),
                      _timeless((out / "j.xml").read_text()), baselines)
        shutil.rmtree(out)
    assert runs[2] == runs[1]
    assert pools == [2]  # --jobs 1 checked here; --jobs 2 on one pool of two processes
    code, lines, report, _junit, baselines = runs[1]
    assert code == 2 and len(baselines) == 3  # the broken spec has no certificate
    assert [ln.split()[0] for ln in lines.splitlines()[1:5]] == ["FAIL", "ERROR", "FAIL", "PASS"]  # sorted paths
    assert [s["status"] for s in report["specs"]] == ["fail", "error", "fail", "pass"]


def test_jobs_with_a_spec_on_stdin_checks_it_here_in_its_place(cli, specs, monkeypatch):
    import io

    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(FAILING.encode())))
    res = cli("check", specs["broken"], "-", specs["failing"], "--jobs", "2")
    assert res.code == 2
    assert res.out.splitlines()[0] == f"spikecert {__version__} check {specs['broken']} <stdin> {specs['failing']}"
    names = [ln.split()[0:2] for ln in res.out.splitlines()[1:4]]
    assert names == [["ERROR", "broken.toml"], ["FAIL", "unstable"], ["FAIL", "unstable"]]
    assert "  (-)  " in res.out.splitlines()[2]  # the spec read from standard input


def test_check_specs_refuses_a_bad_jobs_at_the_call():
    with pytest.raises(SpecError, match="--jobs: must be a positive integer"):
        runner.check_specs(["a.toml"], jobs=0)  # not only once iterated


@pytest.mark.parametrize("value", ["0", "-2"])
def test_jobs_below_1_exits_2_before_anything_is_certified(cli, specs, monkeypatch, value):
    monkeypatch.setattr(runner, "certify", lambda *a, **k: pytest.fail("certified despite a bad --jobs"))
    res = cli("check", specs["failing"], "--jobs", value)
    assert res.code == 2 and res.out == ""
    assert res.err == f"spikecert check: error: --jobs: must be >= 1 (found {value}); expected a number of processes\n"


def test_a_worker_that_dies_is_an_internal_error_of_its_spec_only(cli, specs, tmp_path, monkeypatch):
    """A worker killed under a spec (a crash, the memory killer) breaks the whole pool, as
    concurrent.futures does: every unfinished spec fails with BrokenProcessPool.  Each is then
    checked again in a process of its own, so only the spec that kills its process is an
    ERROR, a bug (exit 4); the others get their real lines."""
    import concurrent.futures as cf
    from concurrent.futures.process import BrokenProcessPool

    culprit = write(tmp_path / "specs" / "culprit.toml", FAILING.replace("unstable design", "kills its worker"))
    pools = []

    class Pool:  # runs tasks here; a pool running the culprit breaks, failing all it has not finished
        def __init__(self, max_workers, mp_context, initializer, initargs):
            self.max_workers, self.futures = max_workers, []
            pools.append(self)

        def submit(self, fn, path, options):
            future: cf.Future = cf.Future()
            self.futures.append((future, fn, path, options))
            if path == culprit or any(p == culprit for _, _, p, _ in self.futures):
                for f, *_ in self.futures:
                    if not f.done():
                        f.set_exception(BrokenProcessPool("A process in the process pool was terminated abruptly"))
            return future

        def shutdown(self, wait, cancel_futures=False):
            for f, fn, path, options in self.futures:
                if not f.done():
                    f.set_result(fn(path, options))

    def result(future, timeout=None, _real=cf.Future.result):  # an unfinished task runs when awaited
        for pool in pools:
            for f, fn, path, options in pool.futures:
                if f is future and not f.done():
                    f.set_result(fn(path, options))
        return _real(future, timeout)

    monkeypatch.setattr("spikecert._workers.ProcessPoolExecutor", Pool)
    monkeypatch.setattr(cf.Future, "result", result)
    res = cli("check", specs["failing"], culprit, specs["broken"], "--jobs", "2")
    assert res.code == 4
    lines = res.out.splitlines()[1:]  # after the version line
    assert lines[0].startswith("FAIL   unstable design") and "not certified: iss_lmi" in lines[0]
    assert lines[1].startswith("ERROR  culprit.toml")
    assert "internal error: the worker process checking this spec failed (BrokenProcessPool: A process in the " \
        "process pool was terminated abruptly; this is a bug" in lines[1]
    assert lines[2].startswith("ERROR  broken") and "plant.B: is missing" in lines[2]
    assert "3 specs: 0 passed, 1 failed, 2 errors" in lines[-1] and lines[-1].endswith("(exit 4)")
    assert [p.max_workers for p in pools] == [2, 1, 1, 1]  # the broken pool, then each unfinished spec alone


# --------------------------------------------------------------------------- refused combinations (issue 24.5)


@pytest.mark.parametrize(("extra", "message"), [
    (["--validate-horizon", "2"], "--validate-horizon: applies only with --validate"),
    (["--validate-initial", "2"], "--validate-initial: applies only with --validate"),
    (["--max-regression", "0.2"], "--max-regression: applies only with --baseline"),
])
def test_an_option_of_a_mode_not_asked_for_is_refused(cli, specs, monkeypatch, extra, message):
    def no_work(*_args, **_kwargs):
        raise AssertionError("the specs were searched before the options were checked")

    monkeypatch.setattr("spikecert.ci.runner.discover_specs", no_work)
    res = cli("check", specs["failing"], *extra)
    assert res.code == 2 and res.out == "" and res.err.count("\n") == 1
    assert res.err.startswith(f"spikecert check: error: {message}; expected ")


# --------------------------------------------------------------------------- vacuous bounds (issue 24, 7b)

HIGH_GAIN = Path(__file__).parents[1] / "certify" / "specs" / "high_gain_observer.toml"


def test_a_vacuous_certificate_fails_unless_allowed(cli, tmp_path, memo_certify):
    """The high-gain observer loop is certified (sound) with an envelope constant of 5.9e6:
    check exits 1 with the reason, JUnit marks bound_quality a failure; --allow-vacuous
    passes it (the warning still named).  (Its certificate is the session's memo: that of
    tests/certify/test_quality.py.)"""
    spec = HIGH_GAIN
    junit = tmp_path / "j.xml"
    res = cli("check", spec, "--junit", junit)
    assert res.code == 1
    assert "FAIL" in res.out and "vacuous bounds: continuous: envelope constant min_k c_k = 5.86e+06 > 1e+06" in res.out
    assert "--allow-vacuous accepts them" in res.out
    xml = junit.read_text()
    case = xml[xml.index('name="bound_quality"'):]
    assert case.index("<failure") < case.index("</testcase>")
    allowed = cli("check", spec, "--allow-vacuous", "--junit", junit)
    assert allowed.code == 0 and "PASS" in allowed.out and "bound_quality" in allowed.out
    xml = junit.read_text()
    case = xml[xml.index('name="bound_quality"'):]
    assert "<failure" not in case[:case.index("</testcase>")]
