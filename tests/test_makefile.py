"""The Makefile's commands for a newcomer (README): ``make demo`` installs spikecert alone,
``make test`` the test, docs, data, notebook and sweep extras too, then runs ruff and the
fast tier of the suite; ``make test-all`` (what .ci/run runs) ruff, mypy, the API reference
and the whole suite (issues 24, 25).  Read from make's dry run (``-n -B``: every recipe
printed, none run) with the virtual environment at a scratch path."""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")


def dry_run(target: str, venv: Path) -> list[str]:
    """The recipes of ``make target``, with none of the variables of a make running this
    suite (``make test-all PYTEST_WORKERS=1`` passes its own to every make below it)."""
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES")}
    out = subprocess.run(["make", "--no-print-directory", "-n", "-B", target, f"VENV={venv}"], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True, timeout=60).stdout
    return out.splitlines()


def installs(lines: list[str]) -> list[str]:
    return [ln for ln in lines if " -m pip install " in ln and "--upgrade pip" not in ln]


def test_demo_installs_spikecert_alone_then_certifies_simulates_and_reports(tmp_path):
    lines = dry_run("demo", tmp_path / "venv")
    assert installs(lines) == [f"{tmp_path}/venv/bin/python -m pip install --quiet -e ."]
    commands = [ln.split()[1] for ln in lines if ln.startswith(f"{tmp_path}/venv/bin/spikecert ")]
    assert commands == ["certify", "simulate", "report"]


def tools(lines: list[str], venv: Path) -> list[str]:
    """The programs of ``venv`` a recipe runs (the environment assignments before one aside)."""
    words = [ln.split() for ln in lines if " -m pip " not in ln]
    words = [list(itertools.dropwhile(lambda w: "=" in w and not w.startswith("/"), w)) for w in words]
    return [w[0].rsplit("/", 1)[-1] for w in words if w and w[0].startswith(f"{venv}/bin/")]


#: What both test targets set before pytest: BLAS on one thread per worker, bytecode caches allowed.
ENV = "OMP_NUM_THREADS=1 PYTHONDONTWRITEBYTECODE="


def test_test_installs_the_test_extras_and_runs_lint_and_the_fast_tier_on_2_processes(tmp_path):
    venv = tmp_path / "venv"
    lines = dry_run("test", venv)
    assert set(installs(lines)) == {f"{venv}/bin/python -m pip install --quiet -e '.[test]'"}
    assert tools(lines, venv) == ["ruff", "python"]
    assert lines[-1] == f"{ENV} {venv}/bin/python -m pytest -q -n 2 --dist loadfile"


def test_test_all_runs_lint_types_docs_and_the_whole_suite(tmp_path):
    venv = tmp_path / "venv"
    lines = dry_run("test-all", venv)
    assert set(installs(lines)) == {f"{venv}/bin/python -m pip install --quiet -e '.[test]'"}
    assert tools(lines, venv) == ["ruff", "mypy", "sphinx-build", "python"]
    assert lines[-1] == f"SPIKECERT_TEST_ALL=1 {ENV} {venv}/bin/python -m pytest -q -n 2 --dist loadfile"


def test_ci_runs_the_whole_suite():
    commands = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
                if ln.strip().startswith("make ")]
    assert commands == ["make test-all"]


def test_make_venv_is_the_test_environment(tmp_path):
    assert installs(dry_run("venv", tmp_path / "venv")) == [f"{tmp_path}/venv/bin/python -m pip install --quiet "
                                                            "-e '.[test]'"]
