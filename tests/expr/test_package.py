"""spikecert.expr is the ground floor: it imports no other spikecert layer, and not numba."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import spikecert.expr

PACKAGE = Path(spikecert.expr.__file__).parent
ALLOWED = {"spikecert.errors"}


def _spikecert_imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {name for name in found if name == "spikecert" or name.startswith("spikecert.")}


def test_only_errors_is_imported_from_the_rest_of_spikecert() -> None:
    modules = sorted(PACKAGE.glob("*.py"))
    assert len(modules) >= 8
    outside = {path.name: _spikecert_imports(path) - ALLOWED for path in modules}
    assert not any(outside.values()), outside


def test_importing_the_package_loads_neither_numba_nor_other_layers() -> None:
    code = (
        "import sys, spikecert.expr; "
        "print(sorted(m for m in sys.modules if m == 'numba' or m.startswith('spikecert.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    loaded = set(ast.literal_eval(out))
    assert "numba" not in loaded
    assert {m for m in loaded if not m.startswith("spikecert.expr")} <= ALLOWED
