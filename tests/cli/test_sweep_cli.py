"""``spikecert sweep``: exit codes (0 every point ran, 1 some point failed, 2 bad input),
the table written to --out, the summary."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from spikecert.sweep import read_sweep

SMALL = Path(__file__).resolve().parents[1] / "sweep" / "data" / "small_loop.toml"


@pytest.mark.parametrize(("args", "match"), [
    (["--grid", "bandwidth=1,2"], "names 'bandwidth', not a parameter of the spec.*one of the spec's "
                                  r"\[parameters\]: m, w, wf"),
    (["--grid", "wf=linspace(1, 2, 0.5)"], r"--grid: linspace: n = 0.5 is not a positive integer"),
    (["--grid", "wf=os.system(1)"], r"--grid: has a value that is not a number"),
    (["--grid", "wf=1", "--out", "x.json"], r"--out: has an unknown suffix"),
    (["--grid", "wf=1", "--jobs", "0"], r"--jobs: must be >= 1"),
    (["--grid", "wf=1", "--dask-local", "2", "--dask-scheduler", "tcp://x:1"], r"--dask-scheduler: is given"),
    (["--grid", "wf=1", "--max-work", "1e9"], r"--max-work: applies to --simulate only"),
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


def test_help_imports_no_numerical_stack_nor_dask():
    code = ("import sys; from spikecert.cli import main\n"
            "try:\n    main(['sweep', '--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numpy', 'scipy', 'cvxpy', 'numba', 'pandas', 'dask', 'distributed', "
            "'pyarrow') if m in sys.modules), file=sys.stderr)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "--grid NAME=VALUES" in res.stdout
    assert res.stderr.strip().splitlines()[-1] in ("[]", "['numpy']")  # numpy: check's defaults (cli/__init__)
