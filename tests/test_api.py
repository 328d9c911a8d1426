"""The package's public API: the lazily imported names of ``spikecert`` and the one
exception hierarchy of spikecert/errors.py (the model's own tests are in tests/model)."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

import spikecert
from spikecert import errors
from spikecert.errors import (
    DesignError,
    MissingDependency,
    NumericalError,
    SimulationError,
    SolverError,
    SpecError,
    SpikecertError,
)


def test_public_names_resolve():
    for name in spikecert.__all__:
        assert getattr(spikecert, name) is not None
    with pytest.raises(AttributeError, match="module 'spikecert' has no attribute 'no_such_name'"):
        spikecert.no_such_name  # noqa: B018


@pytest.mark.parametrize("name", sorted(spikecert._EXPORTS))
def test_each_export_is_the_object_of_its_home_module(name):
    home = importlib.import_module(spikecert._EXPORTS[name])
    assert getattr(spikecert, name) is getattr(home, name)
    assert name in getattr(home, "__all__", ()), f"{name} is exported but not in {home.__name__}.__all__"


def test_dir_lists_exactly_the_public_names():
    assert dir(spikecert) == sorted(["__version__", "certify", "simulate", "sweep", "verify", *spikecert._EXPORTS])


def test_the_stages_are_subpackages_that_can_be_called(monkeypatch):
    """``spikecert.certify`` / ``spikecert.simulate`` are the subpackages and the verbs:
    calling one calls its function of the same name (spikecert/_callable.py)."""
    import types

    import spikecert.certify
    import spikecert.simulate
    import spikecert.sweep
    import spikecert.verify

    for name in ("certify", "simulate", "sweep", "verify"):
        module = getattr(spikecert, name)
        assert isinstance(module, types.ModuleType) and callable(module)
        assert module is importlib.import_module(f"spikecert.{name}")
    seen = []
    for name in ("certify", "simulate", "sweep", "verify"):
        monkeypatch.setattr(getattr(spikecert, name), name, lambda *a, _n=name, **k: seen.append((_n, a, k)) or _n)
    assert spikecert.certify("spec.toml", deltas=[0.1]) == "certify"
    assert spikecert.simulate("spec.toml", None, horizon=2.0) == "simulate"
    assert spikecert.sweep("spec.toml", {"delta": [0.1]}, jobs=1) == "sweep"
    assert spikecert.verify("spec.toml", "cert.json") == "verify"
    assert seen == [("certify", ("spec.toml",), dict(deltas=[0.1])),
                    ("simulate", ("spec.toml", None), dict(horizon=2.0)),
                    ("sweep", ("spec.toml", {"delta": [0.1]}), dict(jobs=1)),
                    ("verify", ("spec.toml", "cert.json"), {})]


def test_import_is_lazy():
    """``import spikecert`` (the CLI's --help, the pytest plugin) loads no numerical stack."""
    code = ("import sys, spikecert; "
            "print(sorted(m for m in ('numpy', 'scipy', 'cvxpy', 'numba', 'control') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("cls", "bases"), [
    (SpecError, (SpikecertError, ValueError)),
    (DesignError, (SpikecertError, ValueError)),
    (SolverError, (SpikecertError, RuntimeError)),
    (NumericalError, (SolverError, SpikecertError, RuntimeError)),
    (SimulationError, (SpikecertError, RuntimeError)),
    (MissingDependency, (SpikecertError, ImportError)),
])
def test_exception_hierarchy(cls, bases):
    for base in bases:
        assert issubclass(cls, base), f"{cls.__name__} is not a {base.__name__}"


def test_an_optional_package_is_imported_or_named_with_its_pip_line(monkeypatch):
    import json

    from spikecert._optional import require

    assert require("json", "data", "a test") is json
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(MissingDependency, match=r"^--out x\.parquet needs pyarrow, an optional dependency of "
                                                r"spikecert, which does not import \(.*\): "
                                                r"pip install 'spikecert\[sweep\]'$"):
        require("pyarrow.parquet", "sweep", "--out x.parquet")


def test_every_public_exception_derives_from_spikecert_error():
    for name in errors.__all__:
        assert issubclass(getattr(errors, name), SpikecertError), name


@pytest.mark.parametrize(("kwargs", "text"), [
    (dict(), "is bad"),
    (dict(path="plant.A[1][2]"), "plant.A[1][2]: is bad"),
    (dict(file="a.toml"), "a.toml: is bad"),
    (dict(file="a.toml", path="plant.A", found=[1, 2], expected="a square matrix"),
     "a.toml: plant.A: is bad (found [1, 2]); expected a square matrix"),
    (dict(found=0), "is bad (found 0)"),
    (dict(found="x" * 100), "is bad (found '" + "x" * 76 + "...)"),
])
def test_spec_error_message_names_file_path_found_and_expected(kwargs, text):
    exc = SpecError("is bad", **kwargs)
    assert str(exc) == text
    assert exc.message == "is bad"


def test_spec_error_with_context_prefixes_the_path_once():
    exc = SpecError("is bad", path="A", found=3, expected="x")
    moved = exc.with_context(file="s.toml", prefix="plant")
    assert str(moved) == "s.toml: plant.A: is bad (found 3); expected x"
    assert str(moved.with_context(prefix="plant")) == str(moved)  # already below the prefix
    assert str(SpecError("is bad").with_context(prefix="plant")) == "plant: is bad"
    assert str(exc) == "A: is bad (found 3); expected x"  # the original is unchanged


def test_numerical_error_names_its_stage():
    exc = NumericalError("the integral does not converge", stage="kernel L1 norm")
    assert exc.stage == "kernel L1 norm"
    assert str(exc) == "kernel L1 norm: the integral does not converge"


def test_the_license_file_is_the_license_pyproject_declares():
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    declared = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["project"]["license"]
    text = (root / "LICENSE").read_text(encoding="utf-8")
    assert text.splitlines()[0] == f"{declared} License"
    assert "Permission is hereby granted, free of charge" in text  # the MIT grant, whole
