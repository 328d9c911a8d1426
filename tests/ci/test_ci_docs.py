"""docs/ci.md and .pre-commit-hooks.yaml: run the commands they contain, as written.

The GitHub Actions workflow's ``run:`` steps (all but the install step) and the
pre-commit hooks (entry + args + the file names pre-commit would pass) are run as
subprocesses with the installed ``spikecert`` console script, in a temporary design
repository.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import xmlschema
import yaml
from ci_support import XSD, write_spec

from spikecert.cli import main

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "ci.md"
HOOKS = ROOT / ".pre-commit-hooks.yaml"
BIN = Path(sys.executable).parent

_FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", re.M | re.S)


def _blocks(lang: str) -> list[str]:
    return [body for kind, body in _FENCE.findall(DOC.read_text(encoding="utf-8")) if kind == lang]


def _block_titled(lang: str, title: str) -> str:
    hits = [b for b in _blocks(lang) if b.splitlines()[0].strip() == f"# {title}"]
    assert len(hits) == 1, f"docs/ci.md: expected one ```{lang} block starting with '# {title}'"
    return hits[0]


def _commands(script: str) -> list[list[str]]:
    """The commands of a shell snippet (comments dropped, backslash continuations joined)."""
    text = re.sub(r"\\\n", " ", script)
    out = []
    for line in text.splitlines():
        line = line.split(" #", 1)[0].strip()
        if line and not line.startswith("#"):
            out.append(shlex.split(line))
    return out


def _run(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    assert (BIN / argv[0]).exists(), f"{argv[0]} is not installed in {BIN}"
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    return subprocess.run([str(BIN / argv[0]), *argv[1:]], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


def _workflow() -> dict:
    return yaml.safe_load(_block_titled("yaml", ".github/workflows/spikecert.yml"))


def _workflow_commands() -> list[list[str]]:
    """The spikecert commands of the workflow's run steps; the only other step is the install."""
    (job,) = _workflow()["jobs"].values()
    commands = []
    for step in job["steps"]:
        if "run" not in step:
            continue
        for argv in _commands(step["run"]):
            if argv[:4] == ["python", "-m", "pip", "install"]:
                continue  # the environment under test already has spikecert
            assert argv[0] == "spikecert", f"unexpected workflow command {argv}"
            commands.append(argv)
    return commands


@pytest.fixture
def design_repo(tmp_path) -> Path:
    """A design repository: two designs, plus TOML files that are not specs."""
    write_spec(tmp_path / "designs" / "loop.spikecert.toml")
    write_spec(tmp_path / "designs" / "sub" / "faster.spikecert.toml", pole=-30)
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "designs"\n', encoding="utf-8")
    return tmp_path


def _files_for(pattern: str, repo: Path) -> list[str]:
    """What pre-commit passes: repository files matching the hook's ``files`` regex."""
    names = sorted(p.relative_to(repo).as_posix() for p in repo.rglob("*") if p.is_file()
                   and not any(part.startswith(".") for part in p.relative_to(repo).parts))
    return [n for n in names if re.search(pattern, n)]


def test_workflow_is_well_formed():
    wf = _workflow()
    triggers = wf.get("on", wf.get(True))  # YAML 1.1 reads the key `on` as True
    assert "pull_request" in triggers
    (job,) = wf["jobs"].values()
    uses = [s.get("uses", "") for s in job["steps"]]
    assert uses[0].startswith("actions/checkout@")
    publish = next(s for s in job["steps"] if s.get("uses", "").startswith("mikepenz/action-junit-report@"))
    assert publish["if"] == "always()"  # results are published when the gate fails too
    (check,) = _workflow_commands()
    assert check[:2] == ["spikecert", "check"]
    assert check[check.index("--junit") + 1] == publish["with"]["report_paths"]


@pytest.mark.slow
def test_github_workflow_commands_gate_the_designs(design_repo):
    (write_cmd,) = [argv for argv in (_commands(b) for b in _blocks("sh")) for argv in argv
                    if "--write-baseline" in argv]
    r = _run(write_cmd, design_repo)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (design_repo / ".spikecert-baseline" / "designs" / "loop.spikecert.json").is_file()
    assert (design_repo / ".spikecert-baseline" / "designs" / "sub" / "faster.spikecert.json").is_file()

    (check,) = _workflow_commands()
    r = _run(check, design_repo)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2 specs: 2 passed, 0 failed, 0 errors" in r.stdout
    assert "pyproject" not in r.stdout
    junit = design_repo / check[check.index("--junit") + 1]
    xmlschema.XMLSchema(str(XSD)).validate(str(junit))
    (job,) = _workflow()["jobs"].values()
    kept = next(s for s in job["steps"] if s.get("uses", "").startswith("actions/upload-artifact@"))
    for name in kept["with"]["path"].split():
        assert (design_repo / name).is_file(), f"the workflow keeps {name}, which the check did not write"

    # a pull request that makes a design worse fails the same step
    write_spec(design_repo / "designs" / "loop.spikecert.toml", noise_amp=0.05)
    r = _run(check, design_repo)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "baseline REGRESSED" in r.stdout


def _hooks() -> dict:
    hooks = yaml.safe_load(HOOKS.read_text(encoding="utf-8"))
    assert isinstance(hooks, list)
    return {h["id"]: h for h in hooks}


def test_hook_definition_is_well_formed():
    hooks = _hooks()
    hook = hooks["spikecert-check"]
    assert {"id", "name", "entry", "language"} <= set(hook)
    assert hook["language"] == "python"  # pre-commit installs this repository: it must be a package
    assert (ROOT / "pyproject.toml").is_file()
    assert re.search(hook["files"], "designs/arm.spikecert.toml")
    assert not re.search(hook["files"], "pyproject.toml")
    for title in (".pre-commit-config.yaml", ".pre-commit-config.yaml (local)"):
        config = yaml.safe_load(_block_titled("yaml", title))
        for repo in config["repos"]:
            for h in repo["hooks"]:
                if repo["repo"] != "local":
                    assert h["id"] in hooks, f"docs/ci.md uses hook {h['id']!r}, not in .pre-commit-hooks.yaml"


@pytest.mark.slow
def test_pre_commit_hooks_run_as_documented(design_repo, monkeypatch):
    hooks = _hooks()
    monkeypatch.chdir(design_repo)
    assert main(["check", "designs", "--write-baseline", ".spikecert-baseline", "--quiet"]) == 0
    write_spec(design_repo / "designs" / "loop.spikecert.toml", noise_amp=0.05)  # a worse design, staged
    invocations = []
    remote = yaml.safe_load(_block_titled("yaml", ".pre-commit-config.yaml"))
    for h in remote["repos"][0]["hooks"]:
        definition = hooks[h["id"]]
        invocations.append(shlex.split(definition["entry"]) + h.get("args", [])
                           + _files_for(definition["files"], design_repo))
    local = yaml.safe_load(_block_titled("yaml", ".pre-commit-config.yaml (local)"))
    for h in local["repos"][0]["hooks"]:
        invocations.append(shlex.split(h["entry"]) + h.get("args", []) + _files_for(h["files"], design_repo))
    assert len(invocations) == 2
    for argv in invocations:
        assert argv[-2:] == ["designs/loop.spikecert.toml", "designs/sub/faster.spikecert.toml"]
        r = _run(argv, design_repo)
        assert r.returncode == 1, r.stdout + r.stderr  # the regression blocks the commit
        assert "REGRESSED" in r.stdout
        assert re.search(r"^PASS .*faster\.spikecert\.toml", r.stdout, re.M)
