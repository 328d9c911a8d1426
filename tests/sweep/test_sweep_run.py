"""spikecert.sweep.run: every point loaded with its values, certified (and simulated);
a failing point is a row; the table is the same serially, on a process pool and on a
Dask cluster, bit for bit."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

import spikecert
from spikecert.errors import SpecError
from spikecert.spec import load_spec
from spikecert.sweep.run import plan, sweep

SMALL = Path(__file__).resolve().parent / "data" / "small_loop.toml"
GRID = {"wf": [20, 40], "m": [0, 1]}  # m = 0 does not load (1/m)


@pytest.fixture(scope="module")
def serial():
    return sweep(SMALL, GRID, jobs=1)


def test_a_point_that_does_not_load_is_one_row_with_its_error(serial):
    failed = serial[serial["m"] == 0]
    assert failed["point"].tolist() == [0, 2] and failed["wf"].tolist() == [20.0, 40.0]
    assert all("parameters" in e or "1/m" in e or "plant.B" in e for e in failed["error"]), failed["error"].tolist()
    assert failed["case"].tolist() == ["", ""] and failed["ultimate_bound"].isna().all()
    ok = serial[serial["m"] == 1]
    assert ok["point"].tolist() == [1, 1, 3, 3] and (ok["error"] == "").all()
    assert ok["case"].tolist() == ["continuous", "Delta = 0.01"] * 2 and (ok["verdict"] == "certified").all()


def test_a_parameter_is_replaced_before_the_spec_is_built(serial, tmp_path):
    """The point wf = 20 is the spec itself; wf = 40 is the spec with wf = 40 written in."""
    ok = serial[serial["m"] == 1]
    spiking = ok[~ok["continuous"].astype(bool)]
    at20, at40 = spiking["ultimate_bound"].tolist()
    cert = spikecert.certify(SMALL)
    assert at20 == cert.bounds[1].ultimate_bound_xp
    text = SMALL.read_text().replace("wf = 20 ", "wf = 40 ")
    (tmp_path / "wf40.toml").write_text(text)
    assert at40 == spikecert.certify(tmp_path / "wf40.toml").bounds[1].ultimate_bound_xp
    assert at40 != at20
    assert spiking["delta"].tolist() == [0.01, 0.01] and math.isnan(ok["delta"].iloc[0])


def test_a_process_pool_gives_the_same_table(serial):
    pool = sweep(SMALL, GRID, jobs=2)
    pd.testing.assert_frame_equal(pool, serial, check_exact=True)


def test_a_loop_built_in_python_sweeps_thresholds_only():
    study = load_spec(SMALL)
    with pytest.raises(SpecError, match="names the parameter 'wf' but a loop built in Python"):
        sweep(study, {"wf": [1.0]})
    df = spikecert.sweep(study, {"delta": [0.02]}, jobs=1)  # the subpackage is callable
    assert df["case"].tolist() == ["continuous", "Delta = 0.02"] and df["delta"].tolist() == [0.02, 0.02]
    assert (df["verdict"] == "certified").all()


def test_the_tasks_of_a_simulating_sweep():
    p = plan(SMALL, ["delta=0.01,0.02", "ics=4"], simulate=True, ics_per_task=3)
    assert [(t.point, t.chunk, t.ic_range) for t in p.tasks] == [(0, 0, (0, 3)), (0, 1, (3, 4)),
                                                                  (1, 0, (0, 3)), (1, 1, (3, 4))]
    assert len(plan(SMALL, ["delta=0.01"]).tasks) == 1
    with pytest.raises(SpecError, match="ics_per_task: must be a positive integer"):
        plan(SMALL, ["delta=0.01"], simulate=True, ics_per_task=0)


def test_a_sweep_whose_simulations_are_absurd_is_refused_before_any_task_runs():
    """Issue 24.4: the steps alone (each point's spike rates are known once it is certified)."""
    with pytest.raises(SpecError, match=r"^--max-work: the run is too long to start: about [0-9.]+e1[0-9] integrator "
                                        r"steps \(horizon 1e12 s x 8 trajectories: the initial conditions of 2 "
                                        r"points, x 2 cases at least; a step per largest step of the loop\)"):
        plan(SMALL, ["delta=0.01,0.02", "ics=2"], simulate=True, horizon=1e12)
    assert len(plan(SMALL, ["delta=0.01,0.02", "ics=2"], simulate=True, horizon=1e12, max_work=math.inf).tasks) == 2
    plan(SMALL, ["delta=0.01,0.02"], horizon=1e12)  # nothing simulated: nothing to refuse


@pytest.mark.slow
def test_a_dask_cluster_gives_the_local_table_bit_for_bit():
    """A real LocalCluster of 2 worker processes, each initial condition its own task,
    against one task per point in this process."""
    distributed = pytest.importorskip("distributed")
    grid = {"wf": [20, 40], "delta": [0.01, 0.02]}
    local = sweep(SMALL, grid, simulate=True, max_ics=2, horizon=1.0, jobs=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        remote = sweep(SMALL, grid, simulate=True, max_ics=2, horizon=1.0, executor=client.get_executor(),
                       ics_per_task=1)
    pd.testing.assert_frame_equal(remote, local, check_exact=True)
    assert (local["validation"] == "sound").all() and (local["n_ics"] == 2).all()
    assert local["delta"].tolist() == [0.01, 0.01, 0.02, 0.02] * 2
    assert (local.loc[~local["continuous"].astype(bool), "mean_spike_rate"] > 0).all()
