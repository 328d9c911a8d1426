"""The test tree mirrors the package (STYLE.md "Tests mirror the package"; issue 9): every
top-level module and subpackage of spikecert/ has tests/<name>/ (with test files) or
tests/test_<name>.py, or is listed below with the file that tests it; and every folder of
tests/ is named after a part of the package or is listed as cross-cutting."""

from __future__ import annotations

import pkgutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "spikecert"
TESTS = ROOT / "tests"

# Parts of spikecert/ tested somewhere else than tests/<name>/ or tests/test_<name>.py:
# name -> (the test file, a text that file must contain to show it really tests that part).
TESTED_ELSEWHERE = {
    # ``python -m spikecert``: an entry point of the CLI, run with the other top-level CLI tests
    "__main__": ("tests/cli/test_main_cli.py", '"-m", "spikecert"'),
    # private coercion helper: its public face is every model constructor; tested beside linalg
    "_matrix": ("tests/linalg/test_linalg_matrix.py", "from spikecert._matrix import"),
    # the exception hierarchy is public API (re-exported by spikecert/__init__.py)
    "errors": ("tests/test_api.py", "from spikecert.errors import"),
    # what makes spikecert.certify / spikecert.simulate callable: part of the public API
    "_callable": ("tests/test_api.py", "spikecert/_callable.py"),
    # numba's cache directory and warm markers of the kernels: tested beside the simulator
    "_jit": ("tests/simulate/test_kernel_cache.py", "from spikecert._jit import"),
    # the process pools of sweep --jobs and check --jobs: tested beside the sweep
    "_workers": ("tests/sweep/test_sweep_workers.py", "from spikecert._workers import"),
    # the warning filters of the CLI and of every worker process: tested with the CLI's main
    "_warnings": ("tests/cli/test_main_cli.py", "from spikecert._warnings import"),
    # the importer of optional packages: its error is public API (errors.MissingDependency)
    "_optional": ("tests/test_api.py", "from spikecert._optional import require"),
}

# Folders of tests/ that test across the package rather than one part of it.
CROSS_CUTTING = {
    "fuzz": "random spec files through the loader, certify and the CLI",
    "schema": "the JSON Schemas of docs/schema/ against every spec, example and output",
}

# Folders of tests/ that hold documents the tests read, and no tests.
DATA_FOLDERS = {
    "data": "the golden certificates and simulations that tests/test_golden.py compares with (issue 25)",
}



def package_parts(package: Path) -> dict[str, bool]:
    """Top-level modules and subpackages of ``package``: name -> is a subpackage."""
    return {m.name: m.ispkg for m in pkgutil.iter_modules([str(package)])}


def has_tests(tests: Path, name: str) -> bool:
    return any((tests / name).glob("test_*.py")) or (tests / f"test_{name}.py").is_file()


def unmirrored(package: Path, tests: Path, elsewhere) -> list[str]:
    """The parts of ``package`` with neither their own tests nor an entry in ``elsewhere``."""
    return sorted(name for name in package_parts(package) if name not in elsewhere and not has_tests(tests, name))


def orphan_test_folders(package: Path, tests: Path, cross_cutting) -> list[str]:
    """Folders of ``tests`` named after no part of ``package`` (and not cross-cutting)."""
    parts = package_parts(package)
    folders = [p.name for p in tests.iterdir() if p.is_dir() and not p.name.startswith(("_", "."))]
    return sorted(f for f in folders if f not in parts and f not in cross_cutting and f not in DATA_FOLDERS)


# --------------------------------------------------------------------------- the rule, on the real tree


def test_every_part_of_the_package_has_tests():
    missing = unmirrored(PACKAGE, TESTS, TESTED_ELSEWHERE)
    assert not missing, (f"no tests/<name>/test_*.py or tests/test_<name>.py for {missing}: add them, or list "
                         "the part in TESTED_ELSEWHERE with the file that tests it")


def test_every_test_folder_mirrors_a_part_of_the_package():
    orphans = orphan_test_folders(PACKAGE, TESTS, CROSS_CUTTING)
    assert not orphans, f"tests/{orphans} match no module or subpackage of spikecert/ (renamed? cross-cutting?)"


def test_the_walk_finds_the_package():
    """Not vacuous: the walk sees the parts STYLE.md names, subpackages as subpackages."""
    parts = package_parts(PACKAGE)
    for name in ("certify", "ci", "cli", "model", "reports", "simulate", "spec"):
        assert parts.get(name) is True, name
    for name in ("design", "linalg", "errors", "tolerances", "_matrix", "__main__"):
        assert parts.get(name) is False, name


@pytest.mark.parametrize("name", sorted(TESTED_ELSEWHERE))
def test_each_entry_of_tested_elsewhere_is_real_and_tested_there(name):
    path, needle = TESTED_ELSEWHERE[name]
    assert name in package_parts(PACKAGE), f"TESTED_ELSEWHERE lists {name}, which spikecert/ does not have"
    assert not has_tests(TESTS, name), f"{name} now has its own tests: drop it from TESTED_ELSEWHERE"
    target = ROOT / path
    assert target.is_file(), f"{name}: {path} does not exist"
    assert needle in target.read_text(encoding="utf-8"), f"{path} does not test {name} ({needle!r} not found)"


def test_data_folders_hold_documents_and_no_tests():
    for name in DATA_FOLDERS:
        assert (TESTS / name).is_dir() and any((TESTS / name).rglob("*.json")), f"tests/{name} holds no documents"
        assert not any((TESTS / name).rglob("test_*.py")), f"tests/{name} holds tests: a data folder holds none"
        assert name not in package_parts(PACKAGE), f"tests/{name} is named after a part of spikecert/"


def test_cross_cutting_folders_exist_and_are_not_package_parts():
    for name in CROSS_CUTTING:
        assert any((TESTS / name).glob("test_*.py")), f"tests/{name} has no test files"
        assert name not in package_parts(PACKAGE), f"tests/{name} mirrors spikecert/{name}: not cross-cutting"


def test_the_expression_language_is_a_package_mirrored_by_tests_expr():
    assert "expr" not in TESTED_ELSEWHERE and "expr" not in CROSS_CUTTING  # no way around tests/expr/
    assert not (PACKAGE / "spec" / "expr.py").exists() and not (PACKAGE / "simulate" / "program.py").exists()
    assert package_parts(PACKAGE).get("expr") is True, "spikecert/expr/ has no __init__.py"
    assert any((TESTS / "expr").glob("test_*.py")), "spikecert/expr/ is not mirrored by tests/expr/test_*.py"


# --------------------------------------------------------------------------- the rule can fail


@pytest.fixture
def tree(tmp_path):
    """A package ``pkg`` (a.py, sub/, _private.py, __main__.py) and a partial ``tests`` tree."""
    pkg, tests = tmp_path / "pkg", tmp_path / "tests"
    for rel in ("__init__.py", "a.py", "_private.py", "__main__.py", "sub/__init__.py", "sub/inner.py"):
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text("", encoding="utf-8")
    for rel in ("a/test_a.py", "test_sub.py", "empty/notes.txt", "stale/test_stale.py", "__pycache__/x.pyc"):
        (tests / rel).parent.mkdir(parents=True, exist_ok=True)
        (tests / rel).write_text("", encoding="utf-8")
    return pkg, tests


def test_unmirrored_names_what_lacks_tests(tree):
    pkg, tests = tree
    assert package_parts(pkg) == {"__main__": False, "_private": False, "a": False, "sub": True}
    assert unmirrored(pkg, tests, {}) == ["__main__", "_private"]
    assert unmirrored(pkg, tests, {"__main__": None}) == ["_private"]
    (tests / "_private").mkdir()
    assert unmirrored(pkg, tests, {"__main__": None}) == ["_private"]  # a folder without test files is no test
    (tests / "_private" / "test_private.py").write_text("", encoding="utf-8")
    assert unmirrored(pkg, tests, {"__main__": None}) == []


def test_orphan_folders_are_found(tree):
    pkg, tests = tree
    assert orphan_test_folders(pkg, tests, {}) == ["empty", "stale"]
    assert orphan_test_folders(pkg, tests, {"stale": "why"}) == ["empty"]


def test_test_module_names_are_unique():
    """pytest imports test modules by their basename (rootdir, no packages): two test files
    of the same name in different folders stop the whole run at collection."""
    names = [p.name for p in TESTS.rglob("test_*.py")]
    assert len(names) == len(set(names)), sorted({n for n in names if names.count(n) > 1})


def test_a_frozen_dataclass_is_set_only_while_it_is_built():
    """STYLE "frozen means frozen": object.__setattr__ only inside __init__ / __post_init__
    (normalising what the constructor was given), never on a built object (issue 25: the
    loader, sweep and design patched Study.source and Study.sha256 after the fact)."""
    import ast

    outside = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr == "__setattr__" and \
                    isinstance(node.value, ast.Name) and node.value.id == "object":
                up = parents.get(node)
                while up is not None and not isinstance(up, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    up = parents.get(up)
                if up is None or up.name not in ("__init__", "__post_init__"):
                    outside.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert outside == []


# The places the link redesign (issue 25) left the word and the model in: where the
# word "actuator" may be spelled (the role's declaration, the loader and the public
# keywords of the python-control entry and of design), and the model's files' size.
ACTUATOR_WORD_FILES = {
    "spikecert/__init__.py", "spikecert/control_io.py", "spikecert/design.py", "spikecert/model/__init__.py",
    "spikecert/model/links.py", "spikecert/model/loop.py", "spikecert/spec/loader.py", "spikecert/spec/schema.py",
}


def test_the_word_actuator_is_spelled_only_where_the_role_is_declared_or_loaded():
    spelled = {str(p.relative_to(ROOT)) for p in sorted(PACKAGE.rglob("*"))
               if p.suffix in (".py", ".j2") and "actuator" in p.read_text(encoding="utf-8").lower()}
    assert spelled <= ACTUATOR_WORD_FILES, sorted(spelled - ACTUATOR_WORD_FILES)
    assert len(ACTUATOR_WORD_FILES) <= 8


def test_the_model_is_split_along_what_it_holds():
    assert not (PACKAGE / "model.py").exists()
    sizes = {p.name: len(p.read_text(encoding="utf-8").splitlines()) for p in (PACKAGE / "model").rglob("*.py")}
    assert max(sizes.values()) <= 600, sizes
