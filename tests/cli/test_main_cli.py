"""The ``spikecert`` command itself (spikecert/cli/__init__.py, spikecert/__main__.py): --version,
--help of the program and of every command, ``python -m spikecert``, the mapping of what a
command raises to the documented exit codes, and the rule that every command has its tests."""

from __future__ import annotations

import argparse
import importlib.metadata
import io
import re
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import pytest

import spikecert
import spikecert.cli as cli_main
from spikecert.errors import DesignError, NumericalError, SimulationError, SpecError

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
# The command reference: its "Commands" block shows every option of every command.
REFERENCE = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")

# Where a command is tested when it is not in tests/cli/test_<command>_cli.py.
TESTED_ELSEWHERE = {
    # next to the report fixtures (tests/reports/conftest.py); a tests/cli/test_report_cli.py
    # could not exist besides it anyway: test modules are imported by basename (no __init__.py)
    "report": "tests/reports/test_report_cli.py",
}


def registered_commands() -> dict[str, argparse.ArgumentParser]:
    """The subcommands as the CLI's own parser registers them."""
    parser = cli_main._parser()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert len(subs) == 1
    return dict(subs[0].choices)


def documented_options() -> dict[str, set[str]]:
    """The options of each command in the "Commands" block of docs/cli.md."""
    block = REFERENCE.split("## Commands", 1)[1].split("\n\n", 2)[1]
    usage: dict[str, str] = {}
    current = None
    for line in block.splitlines():
        m = re.match(r"\s+spikecert (\w+)\s", line)
        if m:
            current = m.group(1)
            usage[current] = line
        elif current is not None:
            usage[current] += line
    return {cmd: set(re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", text)) for cmd, text in usage.items()}


def option_strings(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings if s not in ("-h", "--help")}


# --------------------------------------------------------------------------- --version, --help


def test_version_is_the_package_version(cli):
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    version = pyproject["project"]["version"]
    assert spikecert.__version__ == version == importlib.metadata.version("spikecert")
    res = cli("--version")
    assert res.code == 0
    assert res.out == f"spikecert {version}\n" and res.err == ""


def test_top_level_help_lists_every_command(cli):
    res = cli("--help")
    assert res.code == 0 and res.err == ""
    assert res.out.startswith("usage: spikecert [-h] [--version] COMMAND ...")
    for name in registered_commands():
        assert re.search(rf"^\s+{name}\s+\S", res.out, flags=re.M), f"{name} missing from --help:\n{res.out}"
    assert "--version" in res.out


def test_no_command_is_a_usage_error_with_the_help_on_stderr(cli):
    res = cli()
    assert res.code == 2
    assert res.out == "" and res.err.startswith("usage: spikecert")
    assert all(name in res.err for name in registered_commands())


@pytest.mark.parametrize("command", sorted(registered_commands()))
def test_command_help(cli, command):
    res = cli(command, "--help")
    assert res.code == 0 and res.err == ""
    assert res.out.startswith(f"usage: spikecert {command} ")
    for option in option_strings(registered_commands()[command]):
        assert option in res.out, f"{command} --help does not show {option}"


def documented_exit_codes(help_text: str) -> dict[int, str]:
    """{code: meaning} of the "Exit codes: 0: ...; 1: ..." paragraph of a --help text."""
    text = " ".join(help_text.split()).split("Exit codes: ", 1)[1]
    parts = re.split(r"(?:^|; )(\d): ", text)[1:]
    return {int(code): meaning.rstrip(".") for code, meaning in zip(parts[::2], parts[1::2])}


@pytest.mark.parametrize("command", [None, *sorted(registered_commands())])
def test_help_lists_the_exit_codes_each_command_can_return(cli, command):
    """Every --help ends with the exit codes of that command (spikecert.cli.EXIT_CODES): 0, 1,
    2 and 4 (main maps any SpikecertError to 2, any other exception to 4), and 3 only where a
    SimulationError can reach main: simulate, falsify, design (report shows a stopped simulation in the page,
    check --validate counts it as a failed validation); examples computes nothing, so it has no 1."""
    res = cli(*([] if command is None else [command]), "--help")
    assert res.code == 0
    text = " ".join(res.out.split())
    assert text.endswith(" ".join(cli_main.exit_codes_help(command).split()))  # the paragraph closes the help
    codes = documented_exit_codes(res.out)
    assert set(codes) == ({0, 1, 2, 3, 4} if command in (None, "simulate", "falsify", "design") else
                          {0, 2, 4} if command == "examples" else {0, 1, 2, 4})
    assert set(codes) == set(cli_main.EXIT_CODES[command])
    assert "internal error" in codes[4] and "bad input" in codes[2]


def test_every_command_has_its_exit_codes():
    assert set(cli_main.EXIT_CODES) == {None, *registered_commands()}


@pytest.mark.parametrize("command", sorted(registered_commands()))
def test_the_reference_shows_exactly_the_options_of_each_command(command):
    """Each option of the parser appears in the usage line of docs/cli.md (under one of its
    names, e.g. ``-o`` for ``-o/--output``), which shows no option the parser does not have."""
    documented = documented_options()
    assert command in documented, f"docs/cli.md 'Commands' has no usage line for {command}"
    actions = [set(a.option_strings) for a in registered_commands()[command]._actions
               if a.option_strings and "--help" not in a.option_strings]
    missing = [sorted(names) for names in actions if not names & documented[command]]
    assert not missing, f"docs/cli.md does not show {missing} of spikecert {command}"
    unknown = documented[command] - set().union(*actions)
    assert not unknown, f"docs/cli.md shows {sorted(unknown)}, which spikecert {command} does not have"


def test_every_command_module_is_registered():
    """A command module that fails to import is skipped by the parser ("not built yet"): all
    of COMMANDS must actually be there."""
    assert set(registered_commands()) == set(cli_main.COMMANDS)
    assert set(documented_options()) == set(cli_main.COMMANDS)


def test_every_command_has_its_cli_tests():
    """tests/cli/test_<command>_cli.py, or an entry of TESTED_ELSEWHERE whose file runs that command."""
    for command in registered_commands():
        own = ROOT / "tests" / "cli" / f"test_{command}_cli.py"
        if command in TESTED_ELSEWHERE:
            assert not own.exists(), f"{command}: both {own} and TESTED_ELSEWHERE; drop the entry"
            other = ROOT / TESTED_ELSEWHERE[command]
            assert other.is_file(), f"{command}: {other} does not exist"
            assert re.search(rf"""["']{command}["']""", other.read_text(encoding="utf-8")), \
                f"{other} never runs `spikecert {command}`"
        else:
            assert own.is_file(), f"no tests/cli/test_{command}_cli.py for `spikecert {command}`"
    assert set(TESTED_ELSEWHERE) <= set(registered_commands()), "TESTED_ELSEWHERE names an unknown command"


# --------------------------------------------------------------------------- exit codes


def test_exit_codes_are_the_documented_ones():
    codes = dict(OK=0, FAIL=1, INPUT=2, STOPPED=3, INTERNAL=4)
    for name, code in codes.items():
        assert getattr(cli_main, f"EXIT_{name}") == code
    table = README.split("Exit codes (one meaning each", 1)[1].split("\n\n", 2)[1]
    assert re.findall(r"^\| (\d) \|", table, flags=re.M) == ["0", "1", "2", "3", "4"]


def _raise(exc: BaseException):
    def run(args):
        raise exc
    return run


@pytest.mark.parametrize(("exc", "code", "err"), [
    (SimulationError("Zeno guard tripped at t = 0.5"), 3,
     "spikecert certify: simulation stopped: Zeno guard tripped at t = 0.5\n"),
    (SpecError("is bad", file="x.toml", path="plant.A"), 2, "spikecert certify: error: x.toml: plant.A: is bad\n"),
    (DesignError("state feedback: no"), 2, "spikecert certify: error: state feedback: no\n"),
    (NumericalError("does not converge", stage="kernel L1 norm"), 2,
     "spikecert certify: error: kernel L1 norm: does not converge\n"),
    (KeyboardInterrupt(), 130, "spikecert: interrupted\n"),
])
def test_what_a_command_raises_becomes_its_exit_code(cli, monkeypatch, exc, code, err):
    monkeypatch.setattr("spikecert.cli.certify.run", _raise(exc))
    res = cli("certify", "spec.toml")
    assert (res.code, res.err, res.out) == (code, err, "")


# The arguments each command parses before its run (a file that does not exist: run never
# reads it here).
_ARGS = {"certify": ["spec.toml"], "verify": ["spec.toml", "cert.json"], "simulate": ["spec.toml"],
         "falsify": ["spec.toml"],
         "design": ["spec.toml", "--out", "d.toml"], "report": ["spec.toml", "-o", "r.html"], "check": ["spec.toml"],
         "sweep": ["spec.toml"], "examples": ["dir"]}
_STOPPED_AND_BUGS = [(command, code) for command, codes in cli_main.EXIT_CODES.items() if command
                     for code in codes if code in (cli_main.EXIT_STOPPED, cli_main.EXIT_INTERNAL)]


@pytest.mark.parametrize(("command", "code"), _STOPPED_AND_BUGS, ids=[f"{c}-{k}" for c, k in _STOPPED_AND_BUGS])
def test_every_command_returns_its_stopped_and_internal_error_codes(cli, monkeypatch, command, code):
    """Each command's exit 3 (a simulation stopped) and 4 (a bug) of EXIT_CODES, in the fast
    tier (CONTRIBUTING.md, "Test tiers"): the other codes are returned by the commands'
    own tests."""
    assert set(_ARGS) == {c for c in cli_main.EXIT_CODES if c}
    exc = SimulationError("non-finite state at t = 1") if code == cli_main.EXIT_STOPPED else ZeroDivisionError("x")
    monkeypatch.setattr(f"spikecert.cli.{command}.run", _raise(exc))
    monkeypatch.delenv("SPIKECERT_TRACEBACK", raising=False)
    res = cli(command, *_ARGS[command])
    assert res.code == code and res.out == ""
    words = "simulation stopped: non-finite state" if code == cli_main.EXIT_STOPPED else "internal error"
    assert res.err.startswith(f"spikecert {command}: {words}") and res.err.count("\n") == 1, res.err


def test_a_bug_is_one_line_exit_4_and_a_traceback_only_on_request(cli, monkeypatch):
    monkeypatch.setattr("spikecert.cli.certify.run", _raise(ZeroDivisionError("division by zero")))
    monkeypatch.delenv("SPIKECERT_TRACEBACK", raising=False)
    res = cli("certify", "spec.toml")
    assert res.code == 4
    assert res.err == ("spikecert certify: internal error (ZeroDivisionError: division by zero) while processing "
                       "spec.toml; this is a bug in spikecert: please report it with the spec and the command "
                       "(set SPIKECERT_TRACEBACK=1 to see the traceback)\n")
    monkeypatch.setenv("SPIKECERT_TRACEBACK", "1")
    with pytest.raises(ZeroDivisionError, match="division by zero"):
        cli_main.main(["certify", "spec.toml"])


def test_a_closed_pipe_is_exit_1_without_a_message(monkeypatch):
    monkeypatch.setattr("spikecert.cli.check.run", _raise(BrokenPipeError()))
    stderr = io.StringIO()
    monkeypatch.setattr(sys, "stderr", stderr)
    assert cli_main.main(["check", "specs"]) == 1
    assert stderr.closed  # nothing more is written to a pipe that is gone


@pytest.mark.parametrize("code", [0, 1, 3])
def test_the_command_decides_its_exit_code(cli, monkeypatch, code):
    monkeypatch.setattr("spikecert.cli.simulate.run", lambda args: code)
    assert cli("simulate", "spec.toml").code == code


def test_floating_point_warnings_are_not_shown_to_the_user(monkeypatch):
    def run(args):
        warnings.warn("overflow encountered in exp", RuntimeWarning)
        warnings.warn("a message for the user", UserWarning)
        return 0

    monkeypatch.setattr("spikecert.cli.certify.run", run)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert cli_main.main(["certify", "spec.toml"]) == 0
    assert [w.category for w in seen] == [UserWarning]


def test_the_program_leaves_its_objects_to_the_operating_system(monkeypatch):
    """main() as the program (no argv) freezes every object out of the garbage collector on
    the way out: the interpreter's teardown, collecting numba's and scipy's objects, took
    4 s after a short simulate on a loaded machine, longer than a SIGTERM may take
    (issue 24.4).  Called from Python (argv given), nothing is frozen."""
    import gc

    monkeypatch.setattr("spikecert.cli.simulate.run", lambda args: 0)
    gc.unfreeze()
    try:
        assert cli_main.main(["simulate", "spec.toml"]) == 0 and gc.get_freeze_count() == 0
        monkeypatch.setattr(sys, "argv", ["spikecert", "simulate", "spec.toml"])
        assert cli_main.main() == 0 and gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()


# --------------------------------------------------------------------------- python -m spikecert, the script


def test_python_dash_m_spikecert_runs_main_and_passes_its_exit_code_on():
    res = subprocess.run([sys.executable, "-m", "spikecert"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.startswith("usage: spikecert [-h] [--version] COMMAND ...")


def test_console_script_is_installed():
    scripts = {ep.name: ep.value for ep in importlib.metadata.entry_points(group="console_scripts")}
    assert scripts.get("spikecert") == "spikecert.cli:main"
    script = Path(sys.executable).parent / "spikecert"
    assert script.is_file(), f"{script}: the console script is not installed (pip install -e .)"


# The numerical stack: seconds to import (numba, cvxpy), none of it needed to print help
# (issue 13: `spikecert --help` answers in well under 0.3 s; benchmarks/bench_cli.py).
HEAVY = ("numpy", "scipy", "cvxpy", "numba", "control", "pandas", "matplotlib", "jinja2")
LOADED = ("import contextlib, io, json, sys\n"
          "from spikecert.cli import main\n"
          "out = []\n"
          "for argv in json.loads(sys.argv[1]):\n"
          "    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
          "        code = main(argv)\n"
          "    out.append([code, sorted({m.split('.')[0] for m in sys.modules} & set(json.loads(sys.argv[2])))])\n"
          "print(json.dumps(out))\n")


def heavy_modules_after(*argvs: list[str]) -> list[list]:
    """[exit code, heavy packages imported so far] after each of ``argvs``, run in order in
    one fresh interpreter."""
    import json

    res = subprocess.run([sys.executable, "-c", LOADED, json.dumps(argvs), json.dumps(HEAVY)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_help_does_not_load_the_numerical_stack():
    """spikecert/__init__.py keeps `import spikecert` light for the CLI's --help: --version and
    --help of the program and of every command import none of the numerical stack."""
    argvs = [["--version"], ["--help"], *([name, "--help"] for name in registered_commands())]
    assert heavy_modules_after(*argvs) == [[0, []]] * len(argvs)


def test_a_command_that_runs_loads_the_numerical_stack(tmp_path):
    """The check above can fail: running a command (here on a spec that does not exist) imports it."""
    missing = str(tmp_path / "missing.toml")
    help_, (code, loaded) = heavy_modules_after(["certify", "--help"], ["certify", missing])
    assert help_ == [0, []]
    # (cvxpy is not among them: certify/lmi.py imports it where an LMI is built or solved)
    assert code == 2 and {"numpy", "scipy"} <= set(loaded)


@pytest.mark.parametrize("argv", [["--version"], ["--help"], *([name, "--help"] for name in registered_commands())],
                         ids=" ".join)
def test_the_console_script_help_imports_no_numerical_package(argv):
    """`spikecert --version`, `spikecert --help` and `spikecert <command> --help` through the
    installed script, with the interpreter's own import log (-X importtime): nothing of the
    numerical stack is imported (not even numpy)."""
    script = Path(sys.executable).parent / "spikecert"
    res = subprocess.run([sys.executable, "-X", "importtime", str(script), *argv], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0
    if argv == ["--version"]:
        assert res.stdout.strip() == f"spikecert {spikecert.__version__}"
    else:
        assert res.stdout.startswith("usage: spikecert")
    imported = {line.split("|")[-1].strip().split(".")[0] for line in res.stderr.splitlines()
                if line.startswith("import time:")}
    assert "spikecert" in imported and not imported & set(HEAVY)


def test_quiet_float_warnings_silences_numpy_inside_and_nothing_after():
    """The filters of every command and of every worker process (spikecert/_warnings.py)."""
    import warnings

    import numpy as np

    from spikecert._warnings import quiet_float_warnings

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with np.errstate(divide="warn"), quiet_float_warnings():
            np.log(np.zeros(1))
        assert seen == []
        with np.errstate(divide="warn"):
            np.log(np.zeros(1))
        assert [w.category for w in seen] == [RuntimeWarning]
