"""``spikecert sweep``: exit codes (0 every point ran, 1 some point failed, 2 bad input),
the table written to --out, the summary; optional packages checked first; Dask addresses
and clusters without workers (a real LocalCluster in this process)."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from spikecert import __version__
from spikecert.sweep import read_sweep

SMALL = Path(__file__).resolve().parents[1] / "sweep" / "data" / "small_loop.toml"


@pytest.mark.parametrize(("args", "match"), [
    (["--grid", "bandwidth=1,2"], "names 'bandwidth', not a parameter of the spec.*one of the spec's "
                                  r"\[parameters\]: m, w, wf"),
    (["--grid", "wf=linspace(1, 2, 0.5)"], r"--grid: linspace: n = 0.5 is not a positive integer"),
    (["--grid", "wf=os.system(1)"], r"--grid: has a value that is not a number"),
    (["--grid", "wf=1", "--out", "x.json"], r"--out: has an unknown suffix"),
    (["--grid", "wf=1", "--jobs", "0"], r"--jobs: must be >= 1"),
    (["--grid", "wf=1", "--dask-local", "2", "--dask-scheduler", "tcp://x:1"],
     r"argument --dask-scheduler: not allowed with argument --dask-local"),
    (["--grid", "wf=1", "--horizon", "1"], r"--horizon: applies only with --simulate"),
    (["--grid", "wf=1", "--max-ics", "1"], r"--max-ics: applies only with --simulate"),
    (["--grid", "wf=1", "--ics-per-task", "1"], r"--ics-per-task: applies only with --simulate"),
    (["--grid", "wf=1", "--max-work", "1e9"], r"--max-work: applies only with --simulate"),
    (["--grid", "wf=1", "--simulate", "--max-work", "0"], r"--max-work: must be a positive number"),
    (["--grid", "wf=1,2", "--simulate", "--horizon", "1e12"], r"--max-work: the run is too long to start: about "
                                                            r"[0-9.]+e1[0-9] integrator steps \(horizon 1e12 s"),
])
def test_bad_input_is_exit_2_naming_the_option(cli, args, match, tmp_path, monkeypatch):
    import re

    monkeypatch.chdir(tmp_path)
    res = cli("sweep", str(SMALL), *args, "--quiet")
    assert res.code == 2 and res.out == ""
    assert re.search(match, res.err), res.err
    assert not (tmp_path / "x.json").exists()


def test_a_failed_point_is_exit_1_and_its_row(cli, tmp_path):
    out = tmp_path / "s.csv"
    res = cli("sweep", str(SMALL), "--grid", "m=0", "--out", str(out), "--jobs", "1")
    assert res.code == 1, res.err
    assert "spikecert sweep: point 0 failed:" in res.err
    assert "1 points: 0 certified with bounds, 1 failed" in res.out
    assert res.out.splitlines()[0] == f"spikecert {__version__} sweep {SMALL}"
    df, meta = read_sweep(out)
    assert df["point"].tolist() == [0] and df["m"].tolist() == [0.0] and df["error"].iloc[0] != ""
    assert meta["spec"] == str(SMALL) and meta["axes"] == [dict(name="m", values=[0.0])]


def test_every_point_ran_is_exit_0_and_the_table_to_stdout(cli):
    res = cli("sweep", str(SMALL), "--grid", "delta=0.02", "--out", "-", "--jobs", "1")
    assert res.code == 0, res.err
    first, header, *rows = res.out.splitlines()
    assert first.startswith("# spikecert.sweep {") and header.startswith("point,delta,case,continuous")
    assert len(rows) == 2
    assert rows[0].startswith("0,0.02,continuous,True,certified,True,True,,")
    assert rows[1].startswith("0,0.02,Delta = 0.02,False,certified,True,True,,")
    assert "1 points: 1 certified with bounds, 0 failed" in res.err  # the summary leaves stdout to the table
    assert res.err.startswith(f"spikecert {__version__} sweep {SMALL}\n")


def test_help_imports_no_numerical_stack_nor_dask():
    code = ("import sys; from spikecert.cli import main\n"
            "try:\n    main(['sweep', '--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numpy', 'scipy', 'cvxpy', 'numba', 'pandas', 'dask', 'distributed', "
            "'pyarrow') if m in sys.modules), file=sys.stderr)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "--grid NAME=VALUES" in res.stdout
    assert res.stderr.strip().splitlines()[-1] in ("[]", "['numpy']")  # numpy: check's defaults (cli/__init__)


# --------------------------------------------------------------------------- optional packages (issue 24.3)


def _no_work(*_args, **_kwargs):
    raise AssertionError("the sweep started before its optional packages were checked")


@pytest.mark.parametrize(("missing", "args", "needs"), [
    ("pandas", ["--out", "{tmp}/s.csv"], "spikecert sweep (its table) needs pandas"),
    ("pandas", [], "spikecert sweep (its table) needs pandas"),
    ("pyarrow.parquet", ["--out", "{tmp}/s.parquet"], "--out {tmp}/s.parquet needs pyarrow"),
    ("distributed", ["--dask-local", "1"], "--dask-local needs distributed"),
    ("distributed", ["--dask-scheduler", "tcp://127.0.0.1:8786"], "--dask-scheduler needs distributed"),
])
def test_a_missing_optional_package_is_exit_2_with_the_pip_line_before_any_point(cli, tmp_path, monkeypatch,
                                                                                 missing, args, needs):
    monkeypatch.setitem(sys.modules, missing, None)  # `import` fails as when the package is not installed
    monkeypatch.setattr("spikecert.sweep.run.plan", _no_work)
    res = cli("sweep", SMALL, "--grid", "wf=10", *(a.replace("{tmp}", str(tmp_path)) for a in args), "--quiet")
    assert res.code == 2, res.err
    assert res.err.startswith(f"spikecert sweep: error: {needs.replace('{tmp}', str(tmp_path))}, an optional")
    assert res.err.endswith("pip install 'spikecert[sweep]'\n") and res.err.count("\n") == 1
    assert res.out == "" and not list(tmp_path.iterdir())


def test_the_api_says_pandas_is_missing_before_any_point_runs(monkeypatch):
    import spikecert
    from spikecert.errors import MissingDependency

    monkeypatch.setitem(sys.modules, "pandas", None)
    monkeypatch.setattr("spikecert.sweep.run.run_task", _no_work)
    with pytest.raises(ImportError, match=r"needs pandas.*pip install 'spikecert\[sweep\]'") as info:
        spikecert.sweep(str(SMALL), {"wf": [10]}, jobs=1)
    assert isinstance(info.value, MissingDependency)


# --------------------------------------------------------------------------- Dask clusters (issue 24.8)

_RELEASE = threading.Event()  # lets the blocked task of the test below finish
_STARTED = threading.Event()


def _blocked_task(task):
    """A task that runs until the test releases it (its worker is taken away meanwhile)."""
    _STARTED.set()
    _RELEASE.wait(60)
    raise RuntimeError("released")


@pytest.mark.parametrize(("address", "message"), [
    ("nonsense://foo", "--dask-scheduler: has the unknown protocol 'nonsense'"),
    ("tcp://127.0.0.1:abc", "--dask-scheduler: has the port 'abc', not a number 1-65535"),
    ("", "--dask-scheduler: is empty; expected a scheduler address PROTOCOL://HOST:PORT"),
])
def test_a_bad_scheduler_address_is_exit_2_before_any_work(cli, monkeypatch, address, message):
    monkeypatch.setattr("spikecert.sweep.run.plan", _no_work)
    monkeypatch.setattr("spikecert.sweep.run.run_task", _no_work)  # "" ran on the local pool
    res = cli("sweep", SMALL, "--grid", "wf=10", "--dask-scheduler", address, "--quiet")
    assert res.code == 2 and res.err.startswith(f"spikecert sweep: error: {message}") and res.err.count("\n") == 1


@pytest.mark.parametrize(("args", "message"), [
    (["--dask-timeout", "5"], "--dask-timeout: applies only with a Dask cluster"),
    (["--dask-local", "1", "--dask-timeout", "0"], "--dask-timeout: must be positive"),
])
def test_the_dask_timeout_is_checked(cli, monkeypatch, args, message):
    monkeypatch.setattr("spikecert.sweep.run.plan", _no_work)
    res = cli("sweep", SMALL, "--grid", "wf=10", *args, "--quiet")
    assert res.code == 2 and res.err.startswith(f"spikecert sweep: error: {message}")


@pytest.fixture
def cluster():
    """A real Dask LocalCluster in this process (threads, tcp), closed afterwards."""
    import logging

    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=None,
                                  silence_logs=logging.CRITICAL) as lc:
        yield lc


def test_a_cluster_without_workers_is_exit_2_after_the_timeout(cli, cluster, time_limit):
    started = time.monotonic()
    with time_limit(30):
        res = cli("sweep", SMALL, "--grid", "wf=10", "--dask-scheduler", cluster.scheduler_address,
                  "--dask-timeout", "1", "--quiet")
    assert res.code == 2, res.err
    assert res.err.startswith("spikecert sweep: error: --dask-scheduler: has no worker after 1 s")
    assert time.monotonic() - started < 15


def test_a_cluster_that_loses_every_worker_mid_sweep_is_exit_2_not_a_hang(cli, cluster, monkeypatch, time_limit):
    cluster.scale(1)
    cluster.wait_for_workers(1, timeout=30)
    monkeypatch.setattr("spikecert.sweep.run.run_task", _blocked_task)
    monkeypatch.setattr("spikecert.sweep.run.WATCH_INTERVAL", 0.1)
    _STARTED.clear()
    _RELEASE.clear()

    def take_the_workers_away():
        if _STARTED.wait(30):
            cluster.scale(0)

    thief = threading.Thread(target=take_the_workers_away, daemon=True)
    thief.start()
    try:
        with time_limit(30):
            res = cli("sweep", SMALL, "--grid", "wf=10,20", "--dask-scheduler", cluster.scheduler_address,
                      "--dask-timeout", "1", "--quiet")
    finally:
        _RELEASE.set()
        thief.join(5)
    assert res.code == 2, res.err
    assert res.err.startswith("spikecert sweep: error: --dask-scheduler: has had no worker for 1 s with tasks of "
                              "the sweep still pending")
