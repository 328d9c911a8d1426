"""README.md is for users (issue 24): at most 200 lines, the two commands of a fresh
machine, one line per command, the links it gives exist, and every command it shows runs
from an installed wheel outside the repository and prints what the README shows.

The convention of its code blocks: a ```console block holds commands, each on a line
starting with ``$ spikecert``, each followed by the standard output it prints: every line
shown must match the next line printed (trailing spaces aside), ``...`` inside a line
matching any text and a line ``...`` alone any number of lines.  ```sh blocks (make, pip)
set the machine up and are not run here.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import spikecert.cli as cli_main

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")
MAX_LINES = 200
FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", re.M | re.S)


def blocks(lang: str, text: str = README) -> list[str]:
    return [body for kind, body in FENCE.findall(text) if kind == lang]


def console_commands(text: str = README) -> list[tuple[str, list[str]]]:
    """(command, expected output lines) of every console block, in order."""
    runs: list[tuple[str, list[str]]] = []
    for body in blocks("console", text):
        for line in body.splitlines():
            if line.startswith("$ "):
                runs.append((line[2:], []))
            else:
                assert runs, f"console block output before any command: {line!r}"
                runs[-1][1].append(line.rstrip())
    return runs


def output_pattern(expected: list[str]) -> re.Pattern:
    """The whole output a command must print for the lines ``expected`` (see the module)."""
    pieces = [r"(?:[^\n]*\n)*?" if line == "..." else
              r"[^\n]*?".join(re.escape(part) for part in line.split("...")) + r"\n" for line in expected]
    return re.compile("".join(pieces))


def shows(expected: list[str], printed: str) -> bool:
    text = "".join(line.rstrip() + "\n" for line in printed.splitlines())
    return output_pattern(expected).fullmatch(text) is not None


# --------------------------------------------------------------------------- the page


def test_the_readme_is_at_most_200_lines_with_the_two_commands_of_a_fresh_machine():
    assert len(README.splitlines()) <= MAX_LINES
    setup = "\n".join(blocks("sh"))
    assert re.search(r"^make demo\b", setup, re.M) and re.search(r"^make test\b", setup, re.M)


def test_the_command_list_has_one_line_per_command_with_its_help():
    """The words are the parsers' own help (what ``spikecert --help`` prints)."""
    parser = cli_main._parser()
    [sub] = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    helps = {choice.dest: choice.help for choice in sub._choices_actions}
    rows = re.findall(r"^\| `spikecert (\w+)[^`]*` \| (.+) \|$", README, re.M)
    assert [name for name, _ in rows] == list(cli_main.COMMANDS)
    assert {name: text for name, text in rows} == helps


def test_every_link_of_the_readme_exists():
    links = re.findall(r"\]\(([^)#]+)\)", README)
    assert links and [link for link in links if "://" not in link and not (ROOT / link).exists()] == []


def test_the_console_blocks_show_spikecert_commands_and_their_output():
    runs = console_commands()
    assert [shlex.split(command)[:2] for command, _ in runs][:2] == [["spikecert", "examples"],
                                                                     ["spikecert", "certify"]]
    assert all(shlex.split(command)[0] == "spikecert" for command, _ in runs)
    assert all(expected for _, expected in runs), "every command shows at least its first line"


def test_the_output_convention():
    assert shows(["a", "...", "d ... f"], "a\nb\nc\nd e f\n")
    assert shows(["a", "...", "b"], "a\nb\n")  # "..." may stand for no line
    assert shows(["x   (... s)"], "x   (1.5 s)   \n")  # trailing spaces aside
    assert not shows(["a", "b"], "a\nc\n")
    assert not shows(["a"], "a\nmore\n")  # the whole output is shown, or "..." says where it is not
    assert not shows(["a ... c"], "a b\nc\n")  # "..." inside a line stays in the line


# --------------------------------------------------------------------------- from a wheel


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh virtual environment outside the repository with the wheel of this checkout
    installed (its dependencies from pip's index or cache): its bin directory."""
    tmp = tmp_path_factory.mktemp("wheel")
    run = dict(capture_output=True, text=True, timeout=1800)
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-w", str(tmp / "dist")],
                         **run)
    assert res.returncode == 0, res.stderr[-3000:]
    [wheel] = (tmp / "dist").glob("spikecert-*.whl")
    res = subprocess.run([sys.executable, "-m", "venv", str(tmp / "venv")], **run)
    assert res.returncode == 0, res.stderr[-3000:]
    res = subprocess.run([str(tmp / "venv" / "bin" / "python"), "-m", "pip", "install", "--quiet", str(wheel)], **run)
    assert res.returncode == 0, res.stderr[-3000:]
    return tmp / "venv" / "bin"


@pytest.mark.e2e
def test_every_readme_command_runs_from_an_installed_wheel_outside_the_repository(installed, tmp_path):
    """The issue's "Done when": in an empty directory, with only the wheel installed, each
    command of the README exits 0 and prints what the README shows; the examples it copies
    are the repository's; spikecert is imported from the environment, not this checkout."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "FORCE_COLOR")}
    env.update(PATH=f"{installed}{os.pathsep}{env.get('PATH', '')}", XDG_CACHE_HOME=str(tmp_path / "cache"),
               SPIKECERT_CACHE_DIR=str(tmp_path / "certificates"))
    work = tmp_path / "work"
    work.mkdir()
    where = subprocess.run([str(installed / "python"), "-c", "import spikecert; print(spikecert.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert Path(where).is_relative_to(installed.parent) and not Path(where).is_relative_to(ROOT)
    for command, expected in console_commands():
        argv = shlex.split(command)
        res = subprocess.run([str(installed / argv[0]), *argv[1:]], cwd=work, env=env, capture_output=True,
                             text=True, timeout=1800)
        assert res.returncode == 0, f"$ {command}\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}"
        assert shows(expected, res.stdout), f"$ {command}: README shows\n" + "\n".join(expected) + \
            f"\nbut it printed\n{res.stdout}"
    copied = sorted(p.relative_to(work / "examples").as_posix() for p in (work / "examples").rglob("*.toml"))
    assert copied == sorted(p.relative_to(ROOT / "examples").as_posix() for p in (ROOT / "examples").rglob("*.toml"))
