"""``spikecert examples DIR``: copy the bundled example specs out, to run and edit.

The examples are the repository's ``examples/`` folder.  A wheel carries them as
``spikecert/examples`` (setup.py copies them in when the wheel is built); a source checkout
(an editable install) is read in place.  Only the standard library is imported, so
``--help`` stays fast.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import SpecError
from . import EXIT_OK
from ._common import STDIO, banner, write_atomic

__all__ = ["add_parser", "run", "bundled_examples", "example_files"]

# What each folder of the examples is, for the lines printed after copying them.
FOLDERS = {
    "failing": "one spec per check that can fail (certify exits 1)",
    "broken": "specs certify refuses as bad input (exit 2)",
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("examples", help="copy the bundled example specs into a directory",
                       description="Copy the example specs that ship with spikecert (the reference example of "
                                   "THEORY section 6, the cart-pole, their variants with more spiking links and their "
                                   "design variants, "
                                   "failing/ and broken/) into DIR, keeping their folders, and print what was "
                                   "written. DIR is created when it does not exist; files already there are "
                                   "not replaced unless --force.")
    p.add_argument("dir", metavar="DIR", help="the directory to copy the examples into (created if missing)")
    p.add_argument("--force", action="store_true", help="replace example files that already exist in DIR")
    p.add_argument("--quiet", action="store_true", help="print nothing (exit code only)")
    p.set_defaults(run=run)


def bundled_examples() -> Path:
    """The folder of the bundled examples: ``spikecert/examples`` of an installed wheel, else
    the ``examples/`` of the source checkout spikecert is imported from."""
    package = Path(__file__).resolve().parents[1]  # spikecert/
    installed, checkout = package / "examples", package.parent / "examples"
    if installed.is_dir():
        return installed
    if checkout.is_dir() and (package.parent / "pyproject.toml").is_file():
        return checkout
    raise FileNotFoundError(f"the bundled examples are in neither {installed} nor {checkout}: this installation "
                            "of spikecert is incomplete (reinstall it from its wheel)")


def example_files(root: Path) -> list[Path]:
    """Every example spec below ``root``, relative to it: the top-level ones first, then
    each folder's, sorted."""
    return sorted((p.relative_to(root) for p in root.rglob("*.toml")), key=lambda p: (len(p.parts), p.as_posix()))


def _target(directory: str) -> Path:
    """DIR as a directory to write into, created when missing; a SpecError naming it
    otherwise."""
    if directory in ("", STDIO):
        raise SpecError("is not a directory", path="DIR", found=directory,
                        expected="a directory to copy the examples into (standard output takes no folder)")
    target = Path(directory)
    if target.exists() and not target.is_dir():
        raise SpecError("exists and is not a directory", path="DIR", found=directory,
                        expected="a directory, or a path to create one at")
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SpecError(f"cannot be created: {exc.strerror}", path="DIR", found=directory) from None
    return target


def run(args: argparse.Namespace) -> int:
    source = bundled_examples()
    files = example_files(source)
    target = Path(args.dir)
    if target.is_dir() and not args.force:  # refuse before writing anything
        existing = [f.as_posix() for f in files if (target / f).exists() or (target / f).is_symlink()]
        if existing:
            shown = ", ".join(existing[:3]) + (f" and {len(existing) - 3} more" if len(existing) > 3 else "")
            raise SpecError(f"already has {len(existing)} of the {len(files)} example files ({shown})",
                            path="DIR", found=args.dir, expected="a new or empty directory, or --force to replace "
                                                                 "them (nothing was written)")
    target = _target(args.dir)
    created: list[Path] = []
    try:
        for f in files:
            copy = target / f
            new = not copy.exists()
            try:
                copy.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise SpecError(f"cannot be created: {exc.strerror}", path="DIR", found=str(copy.parent)) from None
            write_atomic(copy, (source / f).read_bytes())
            if new:
                created.append(copy)
    except BaseException:
        for copy in created:  # nothing half-copied: the files of this run go again
            copy.unlink(missing_ok=True)
        raise
    if not args.quiet:
        print(banner("examples", args.dir))
        for f in files:
            print((target / f).as_posix())
        folders = sorted({f.parts[0] for f in files if len(f.parts) > 1})
        print(f"{len(files)} example specs written to {target.as_posix()}"
              + "".join(f"; {name}/: {FOLDERS.get(name, 'more examples')}" for name in folders))
        print(f"next: spikecert certify {(target / 'single_link_manipulator.toml').as_posix()}")
    return EXIT_OK
