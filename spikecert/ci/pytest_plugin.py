"""pytest plugin: every ``*.spikecert.toml`` file is a test file, every check a test.

Installed with spikecert (entry point ``pytest11``: ``spikecert``), so ``pytest designs/``
gates a design repository with no test code.  For a spec file ``designs/arm.spikecert.toml``:

* one item per check id of THEORY section 3 (``designs/arm.spikecert.toml::iss_lmi``);
  a ``fail`` fails the item with the check's detail as the message, ``skip`` skips it
  with the reason, ``warn`` passes and emits a :class:`SpikecertCheckWarning` (``-W
  error::spikecert.ci.pytest_plugin.SpikecertCheckWarning`` makes warnings fail);
* ``--spikecert-baseline DIR`` adds a ``baseline`` item (fails on a regression beyond
  ``--spikecert-max-regression``, skipped when the spec has no baseline file);
* ``--spikecert-validate`` adds a ``simulation_envelope`` item (short simulations);
* a spec that does not load is a collection error with the spec error's message.

Each file is certified once, when its first item runs (collection only reads the spec);
the items carry the ``spikecert`` marker (``-m "not spikecert"`` deselects them).  Disable
the plugin with ``-p no:spikecert``.

This module is imported by every pytest run in an environment where spikecert is
installed, so it imports nothing heavy at module level.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

__all__ = ["SPEC_SUFFIX", "SpikecertCheckWarning", "SpecFile", "CheckItem"]

#: File names collected by the plugin.
SPEC_SUFFIX = ".spikecert.toml"


class SpikecertCheckWarning(UserWarning):
    """A check that holds with a caveat (status ``warn``)."""


class SpecCheckFailed(Exception):
    """Raised by an item whose check failed; the message is shown without a traceback."""


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("spikecert", "spikecert design certification (*.spikecert.toml files)")
    group.addoption("--spikecert-baseline", metavar="DIR", default=None,
                    help="compare each spec with its baseline in DIR (written by spikecert check --write-baseline)")
    group.addoption("--spikecert-max-regression", metavar="FRAC", type=float, default=None,
                    help="relative worsening allowed by --spikecert-baseline (default 0.1)")
    group.addoption("--spikecert-validate", action="store_true", default=False,
                    help="add a simulation_envelope item per spec (short simulations against the bounds)")
    group.addoption("--spikecert-allow-vacuous", action="store_true", default=False,
                    help="pass the bound_quality item of a spec whose bounds are vacuous (it fails by default)")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "spikecert: a check of a *.spikecert.toml design (spikecert plugin)")


def pytest_collect_file(file_path: Path, parent: pytest.Collector):
    if file_path.name.endswith(SPEC_SUFFIX):
        return SpecFile.from_parent(parent, path=file_path)
    return None


class SpecFile(pytest.File):
    """A spec file: reads the spec at collection, certifies once on first use."""

    def _options(self) -> dict:
        from .baseline import DEFAULT_MAX_REGRESSION

        cfg = self.config
        frac = cfg.getoption("spikecert_max_regression", None)
        return {
            "baseline_dir": cfg.getoption("spikecert_baseline", None),
            "max_regression": DEFAULT_MAX_REGRESSION if frac is None else frac,
            "run_validation": bool(cfg.getoption("spikecert_validate", False)),
            "allow_vacuous": bool(cfg.getoption("spikecert_allow_vacuous", False)),
        }

    def collect(self):
        from ..certify import CHECK_IDS
        from ..spec import load_spec

        study = load_spec(self.path)  # SpecError -> a collection error (see repr_failure)
        self.spec_name = study.name
        options = self._options()
        for check_id in CHECK_IDS:
            yield CheckItem.from_parent(self, name=check_id, check_id=check_id)
        if options["baseline_dir"] is not None:
            yield BaselineItem.from_parent(self, name="baseline")
        if options["run_validation"]:
            yield ValidationItem.from_parent(self, name="simulation_envelope")

    def outcome(self):
        """The :class:`~spikecert.ci.runner.SpecOutcome` of this file, computed once."""
        cached = getattr(self, "_outcome", None)
        if cached is None:
            from .runner import check_spec

            cached = check_spec(self.path, **self._options())
            self._outcome = cached
            self.config.stash.setdefault(_OUTCOMES, []).append(cached)
        return cached

    def repr_failure(self, excinfo, style=None):
        from ..errors import SpikecertError

        if isinstance(excinfo.value, SpikecertError):
            return f"spikecert: {excinfo.value}"
        # pytest.Collector.repr_failure takes no style (passing one was a TypeError).
        return super().repr_failure(excinfo)


_OUTCOMES = pytest.StashKey[list]()


class _SpecItem(pytest.Item):
    """Shared behaviour: the spec's outcome, failures as plain messages."""

    def __init__(self, *, check_id: str | None = None, **kwargs) -> None:
        super().__init__(**kwargs)
        self.check_id = check_id or self.name
        self.add_marker("spikecert")

    @property
    def spec_file(self) -> SpecFile:
        return self.parent  # type: ignore[return-value]

    def _outcome(self, *, certificate_only: bool = False):
        outcome = self.spec_file.outcome()
        if outcome.certificate is None or (outcome.status == "error" and not certificate_only):
            raise SpecCheckFailed(f"{outcome.path}: could not be checked: {outcome.error}")
        return outcome

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, SpecCheckFailed):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        name = getattr(self.spec_file, "spec_name", None)
        return self.path, None, f"{self.path.name}::{self.name}" + (f" ({name})" if name else "")


class CheckItem(_SpecItem):
    """One check of THEORY section 3 for one spec."""

    def runtest(self) -> None:
        outcome = self._outcome(certificate_only=True)
        cert = outcome.certificate
        try:
            c = cert.check(self.check_id)
        except KeyError:
            raise SpecCheckFailed(f"check {self.check_id!r} is not in the certificate of {self.path}") from None
        self.user_properties.append(("status", c.status))
        if c.margin is not None:
            self.user_properties.append(("margin", c.margin))
        if c.status == "fail":
            margin = "" if c.margin is None else f" (margin {c.margin:.6g})"
            raise SpecCheckFailed(f"{c.id} failed{margin}: {c.detail}\n  {c.title}\n  condition: {c.condition}")
        if c.id == "bound_quality" and outcome.vacuous:
            raise SpecCheckFailed(f"{c.id}: {c.detail}\n  (--spikecert-allow-vacuous accepts vacuous bounds)")
        if c.status == "skip":
            pytest.skip(f"{c.id}: {c.detail}")
        if c.status == "warn":
            warnings.warn_explicit(SpikecertCheckWarning(f"{c.id}: {c.detail}"), SpikecertCheckWarning,
                                   filename=str(self.path), lineno=1)


class BaselineItem(_SpecItem):
    """The certificate against its saved baseline (``--spikecert-baseline``)."""

    def runtest(self) -> None:
        from .baseline import format_comparison

        comp = self._outcome().comparison
        if comp is None or comp.missing:
            pytest.skip(comp.summary() if comp is not None else "no baseline asked for")
        text = "\n".join(format_comparison(comp))
        self.user_properties.append(("baseline", comp.summary()))
        if comp.regressed:
            raise SpecCheckFailed(text)
        if comp.improved:
            print(text)  # shown with -rP; the terminal summary says so too


class ValidationItem(_SpecItem):
    """Short simulations against the certified envelopes (``--spikecert-validate``)."""

    def runtest(self) -> None:
        v = self._outcome().validation
        if v is None or v.status == "skip":
            pytest.skip(v.detail if v is not None else "validation not run")
        if v.status == "fail":
            raise SpecCheckFailed(f"simulation leaves the certified envelope: {v.detail}")


def pytest_terminal_summary(terminalreporter, exitstatus, config: pytest.Config) -> None:
    outcomes = config.stash.get(_OUTCOMES, None)
    if not outcomes:
        return
    tr = terminalreporter
    tr.section("spikecert", sep="-")
    for o in outcomes:
        label = {"pass": "PASS", "fail": "FAIL", "error": "ERROR"}[o.status]
        try:
            shown = o.path.resolve().relative_to(config.rootpath.resolve()).as_posix()
        except ValueError:
            shown = o.path.as_posix()
        line = f"{label:<5} {o.name} ({shown}) {o.wall_time_s:.2f} s"
        if o.reasons:
            line += "  " + "; ".join(o.reasons)
        if o.comparison is not None:
            line += "  [" + o.comparison.summary() + "]"
        tr.write_line(line)
