"""The Makefile's two commands for a newcomer (README): ``make demo`` installs spikecert
alone, ``make test`` the test, docs, data, notebook and sweep extras too, then runs ruff,
mypy, the API reference and pytest (issue 24).  Read from make's dry run (``-n -B``: every
recipe printed, none run) with the virtual environment at a scratch path."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")


def dry_run(target: str, venv: Path) -> list[str]:
    out = subprocess.run(["make", "--no-print-directory", "-n", "-B", target, f"VENV={venv}"], cwd=ROOT,
                         capture_output=True, text=True, check=True, timeout=60).stdout
    return out.splitlines()


def installs(lines: list[str]) -> list[str]:
    return [ln for ln in lines if " -m pip install " in ln and "--upgrade pip" not in ln]


def test_demo_installs_spikecert_alone_then_certifies_simulates_and_reports(tmp_path):
    lines = dry_run("demo", tmp_path / "venv")
    assert installs(lines) == [f"{tmp_path}/venv/bin/python -m pip install --quiet -e ."]
    commands = [ln.split()[1] for ln in lines if ln.startswith(f"{tmp_path}/venv/bin/spikecert ")]
    assert commands == ["certify", "simulate", "report"]


def test_test_installs_the_test_extras_and_runs_lint_types_docs_and_the_suite(tmp_path):
    venv = tmp_path / "venv"
    lines = dry_run("test", venv)
    assert set(installs(lines)) == {f"{venv}/bin/python -m pip install --quiet -e '.[test]'"}
    tools = [ln.split()[0].rsplit("/", 1)[-1] for ln in lines if ln.startswith(f"{venv}/bin/")
             and " -m pip " not in ln]
    assert tools == ["ruff", "mypy", "sphinx-build", "python"] and lines[-1] == f"{venv}/bin/python -m pytest -q"


def test_make_venv_is_the_test_environment(tmp_path):
    assert installs(dry_run("venv", tmp_path / "venv")) == [f"{tmp_path}/venv/bin/python -m pip install --quiet "
                                                            "-e '.[test]'"]
