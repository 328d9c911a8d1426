"""``spikecert examples DIR``: the bundled specs copied out byte for byte, existing files
kept unless --force, a bad DIR refused (exit 2) with nothing written, and where the
examples are found (an installed wheel's ``spikecert/examples``, else the checkout's
``examples/``).  That a wheel carries them is tested by tests/test_readme.py (slow)."""

from __future__ import annotations

from pathlib import Path

import pytest

import spikecert.cli.examples as examples_cli
from spikecert import __version__

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
SHIPPED = sorted(p.relative_to(EXAMPLES).as_posix() for p in EXAMPLES.rglob("*.toml"))


def written(directory: Path) -> list[str]:
    return sorted(p.relative_to(directory).as_posix() for p in directory.rglob("*") if p.is_file())


def test_every_example_is_copied_byte_for_byte_and_listed(cli, tmp_path):
    target = tmp_path / "new" / "dir"  # created, parents too
    res = cli("examples", target)
    assert res.code == 0 and res.err == ""
    assert written(target) == SHIPPED and len(SHIPPED) >= 20
    assert "failing/iss_lmi.toml" in SHIPPED and "broken/repeated_decoder_eigenvalue.toml" in SHIPPED
    for name in SHIPPED:
        assert (target / name).read_bytes() == (EXAMPLES / name).read_bytes(), name
    lines = res.out.splitlines()
    assert lines[0] == f"spikecert {__version__} examples {target}"
    assert sorted(lines[1:1 + len(SHIPPED)]) == sorted((target / name).as_posix() for name in SHIPPED)
    assert lines[1] == (target / "cart_pendulum.toml").as_posix()  # the top-level specs first
    assert lines[-2].startswith(f"{len(SHIPPED)} example specs written to {target.as_posix()}; broken/: ")
    assert lines[-1] == f"next: spikecert certify {(target / 'single_link_manipulator.toml').as_posix()}"


def test_existing_files_are_kept_and_nothing_is_written_without_force(cli, tmp_path):
    (tmp_path / "failing").mkdir()
    mine = tmp_path / "failing" / "iss_lmi.toml"
    mine.write_text("# my edited copy\n")
    res = cli("examples", tmp_path)
    assert res.code == 2 and res.out == ""
    assert res.err == (f"spikecert examples: error: DIR: already has 1 of the {len(SHIPPED)} example files "
                       f"(failing/iss_lmi.toml) (found '{tmp_path}'); expected a new or empty directory, or --force "
                       "to replace them (nothing was written)\n")
    assert written(tmp_path) == ["failing/iss_lmi.toml"] and mine.read_text() == "# my edited copy\n"

    res = cli("examples", tmp_path, "--force", "--quiet")
    assert res.code == 0 and res.out == "" and res.err == ""
    assert written(tmp_path) == SHIPPED and mine.read_bytes() == (EXAMPLES / "failing" / "iss_lmi.toml").read_bytes()


def test_other_files_in_dir_are_left_alone(cli, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    assert cli("examples", tmp_path, "--quiet").code == 0
    assert written(tmp_path) == sorted([*SHIPPED, "notes.txt"]) and (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("make, message", [
    (lambda tmp: tmp / "file.toml", "DIR: exists and is not a directory (found '{dir}'); expected a directory, or a "
                                    "path to create one at"),
    (lambda tmp: tmp / "file.toml" / "sub", "DIR: cannot be created: Not a directory (found '{dir}')"),
    (lambda tmp: "-", "DIR: is not a directory (found '-'); expected a directory to copy the examples into "
                      "(standard output takes no folder)"),
])
def test_a_bad_dir_is_exit_2_with_one_line_and_nothing_written(cli, short_tmp_path, make, message):
    (short_tmp_path / "file.toml").write_text("x")
    target = make(short_tmp_path)
    res = cli("examples", target)
    assert res.code == 2 and res.out == ""
    assert res.err == f"spikecert examples: error: {message.format(dir=target)}\n"
    assert written(short_tmp_path) == ["file.toml"]


def test_a_write_that_fails_midway_removes_what_this_run_wrote(cli, tmp_path, monkeypatch):
    from spikecert.errors import SpecError

    real, calls = examples_cli.write_atomic, []

    def failing(path, data):
        calls.append(path)
        if len(calls) == 5:
            raise SpecError("cannot be written: No space left on device", path=str(path))
        real(path, data)

    monkeypatch.setattr(examples_cli, "write_atomic", failing)
    (tmp_path / "notes.txt").write_text("mine")
    res = cli("examples", tmp_path)
    assert res.code == 2 and "No space left on device" in res.err
    assert written(tmp_path) == ["notes.txt"]


def test_the_examples_are_the_checkout_s_or_the_installed_package_s(tmp_path, monkeypatch):
    """From this checkout (an editable install): the repository's examples/.  From an
    installed package (spikecert/examples beside the module): those, even with an examples/
    folder of someone else in site-packages; neither: a clear error."""
    assert examples_cli.bundled_examples() == EXAMPLES
    site = tmp_path / "site-packages"
    module = site / "spikecert" / "cli" / "examples.py"
    module.parent.mkdir(parents=True)
    (site / "examples").mkdir()  # another distribution's top-level folder: not ours (no pyproject.toml)
    monkeypatch.setattr(examples_cli, "__file__", str(module))
    with pytest.raises(FileNotFoundError, match=r"bundled examples are in neither .*incomplete \(reinstall it from"):
        examples_cli.bundled_examples()
    (site / "spikecert" / "examples").mkdir()
    assert examples_cli.bundled_examples() == site / "spikecert" / "examples"
