"""No magic numbers: every tolerance-sized number of spikecert/ has a name.

A float literal of size <= 1e-6 or >= 1e6 inside a function body is a tolerance, a
safety factor or a budget written where it is used: it belongs in
``spikecert/tolerances.py`` (certificates; passed via ``tol``), in ``SimulationOptions``
(the simulator), or in a named, documented module constant (fixed numbers of an
algorithm, e.g. the integrator's first-step rule).  Module-level constants, dataclass
field defaults and keyword defaults are named, so they pass.  The finer per-file scan of
the certify layer (any 1e+-N, N >= 6, outside tolerances.py) is
``tests/certify/test_tolerance_plumbing.py``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "spikecert"


def magic_literals(source: str) -> list[tuple[int, float]]:
    """(line, value) of tolerance-sized float literals inside function bodies (not in
    their default values)."""
    found: list[tuple[int, float]] = []

    class Visitor(ast.NodeVisitor):
        depth = 0

        def visit_FunctionDef(self, node: ast.FunctionDef | ast.AsyncFunctionDef) -> None:
            self.depth += 1
            for stmt in node.body:
                self.visit(stmt)
            self.depth -= 1

        visit_AsyncFunctionDef = visit_FunctionDef

        def visit_Lambda(self, node: ast.Lambda) -> None:
            self.depth += 1
            self.visit(node.body)
            self.depth -= 1

        def visit_Constant(self, node: ast.Constant) -> None:
            v = node.value
            if self.depth and isinstance(v, float) and v != 0 and (abs(v) <= 1e-6 or abs(v) >= 1e6):
                found.append((node.lineno, v))

    Visitor().visit(ast.parse(source))
    return found


def test_the_scanner_sees_literals_in_code_and_not_named_ones():
    src = ("EPS = 1e-9\n"
           "def f(x, tol=1e-12):\n"
           "    '''1e-8 in prose'''\n"
           "    return x * (1 + 1e-10) + 0.5 + 2e6 + tol  # 1e-7 in a comment\n"
           "g = lambda x: x < 1e-300\n")
    assert magic_literals(src) == [(4, 1e-10), (4, 2e6), (5, 1e-300)]


@pytest.mark.parametrize("path", sorted(str(p.relative_to(ROOT)) for p in PACKAGE.rglob("*.py")))
def test_no_unnamed_tolerances_in_the_package(path):
    found = magic_literals((ROOT / path).read_text(encoding="utf-8"))
    assert not found, (f"{path}: unnamed numbers {found}: give each a name (spikecert/tolerances.py, "
                       "SimulationOptions, or a documented module constant)")
