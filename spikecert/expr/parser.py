"""The safe parser of spec-file expressions.

Spec files hold formulas as strings (``"-a*sin(z1 + x1s)"``).  They are data: the text
is parsed with :func:`ast.parse` (never evaluated) and every node of the Python syntax
tree is checked against a strict whitelist (numbers, names, unary ``+ -``, binary
``+ - * / **``, calls of a function in :data:`~spikecert.expr.FUNCTIONS`) before it
becomes an :class:`~spikecert.expr.Expr` node.  Anything else is a
:class:`~spikecert.errors.SpecError` that names the construct and its column.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Iterable

from spikecert.errors import SpecError

from .arithmetic import CONSTANTS, EXPECTED, FUNCTION_NAMES, FUNCTIONS
from .nodes import BinOp, Call, Const, Expr, Neg, Var

__all__ = ["MAX_LENGTH", "MAX_DEPTH", "parse_expr"]

MAX_LENGTH = 2000
"""Longest expression text accepted."""

MAX_DEPTH = 100
"""Deepest expression tree accepted by :func:`parse_expr`."""

_CONSTRUCTS: dict[type, str] = {
    ast.Attribute: "attributes (x.y)",
    ast.Subscript: "subscripts",
    ast.Lambda: "lambda",
    ast.IfExp: "conditional expressions",
    ast.Compare: "comparisons",
    ast.BoolOp: "boolean operators",
    ast.NamedExpr: "assignment expressions (:=)",
    ast.JoinedStr: "f-strings",
    ast.Starred: "starred arguments",
    ast.ListComp: "comprehensions",
    ast.SetComp: "comprehensions",
    ast.DictComp: "comprehensions",
    ast.GeneratorExp: "comprehensions",
    ast.List: "lists",
    ast.Tuple: "tuples",
    ast.Set: "sets",
    ast.Dict: "dicts",
}
_OPERATORS: dict[type, str] = {
    ast.Add: "+",
    ast.Sub: "-",
    ast.Mult: "*",
    ast.Div: "/",
    ast.Pow: "**",
}

_FORBIDDEN_OPERATORS: dict[type, str] = {
    ast.Mod: "%",
    ast.FloorDiv: "//",
    ast.MatMult: "@",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.BitOr: "|",
    ast.BitXor: "^",
    ast.BitAnd: "&",
    ast.Invert: "~",
    ast.Not: "not",
}


class _Parser:
    """Turns a Python AST into :class:`Expr` nodes, rejecting everything else."""

    def __init__(self, text: str, names: frozenset[str] | None, path: str | None) -> None:
        self.text = text
        self.names = names
        self.path = path
        self.indent = len(text) - len(text.lstrip())

    def fail(self, message: str, node: ast.expr | None = None) -> SpecError:
        if node is not None:
            message += f" (column {node.col_offset + 1 + self.indent})"
        return SpecError(message, path=self.path, found=self.text, expected=EXPECTED)

    def build(self, node: ast.expr, depth: int = 0) -> Expr:
        if depth > MAX_DEPTH:
            raise self.fail(f"expression is nested too deeply (more than {MAX_DEPTH} levels)")
        match node:
            case ast.Constant(value=value):
                return self.number(value, node)
            case ast.Name(id=name):
                return self.name(name, node)
            case ast.UnaryOp(op=ast.USub(), operand=operand):
                return Neg(self.build(operand, depth + 1))
            case ast.UnaryOp(op=ast.UAdd(), operand=operand):
                return self.build(operand, depth + 1)
            case ast.BinOp(op=op, left=left, right=right) if type(op) in _OPERATORS:
                return BinOp(
                    _OPERATORS[type(op)], self.build(left, depth + 1), self.build(right, depth + 1)
                )
            case ast.BinOp(op=op) | ast.UnaryOp(op=op):
                symbol = _FORBIDDEN_OPERATORS.get(type(op), type(op).__name__)
                raise self.fail(f"operator {symbol!r} is not allowed", node)
            case ast.Call():
                return self.call(node, depth)
        construct = _CONSTRUCTS.get(type(node), f"{type(node).__name__} expressions")
        raise self.fail(f"{construct} are not allowed", node)

    def number(self, value: object, node: ast.expr | None = None) -> Const:
        if isinstance(value, bool):
            raise self.fail("boolean literals are not allowed", node)
        if not isinstance(value, (int, float)):
            kind = "complex numbers" if isinstance(value, complex) else f"{type(value).__name__} literals"
            raise self.fail(f"{kind} are not allowed", node)
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise self.fail("number is too large for float64", node)
        return Const(number)

    def name(self, name: str, node: ast.expr) -> Expr:
        if name in CONSTANTS:
            return Const(CONSTANTS[name])
        if name in FUNCTIONS:
            raise self.fail(f"function {name!r} is used without an argument", node)
        if self.names is not None and name not in self.names:
            allowed = ", ".join(sorted(self.names | CONSTANTS.keys()))
            raise self.fail(f"unknown name {name!r}; allowed names are {allowed}", node)
        return Var(name)

    def call(self, node: ast.Call, depth: int) -> Expr:
        func = node.func
        if not isinstance(func, ast.Name):
            raise self.fail("calls of anything but a function name are not allowed", node)
        if func.id not in FUNCTIONS:
            raise self.fail(
                f"call of {func.id!r} is not allowed; allowed functions are {', '.join(FUNCTION_NAMES)}",
                node,
            )
        if node.keywords:
            raise self.fail(f"keyword arguments are not allowed in {func.id}()", node)
        if len(node.args) != 1:
            raise self.fail(
                f"{func.id}() takes exactly one argument, got {len(node.args)}", node
            )
        return Call(func.id, self.build(node.args[0], depth + 1))


def parse_expr(
    text: str | int | float,
    *,
    names: Iterable[str] | None = None,
    path: str | None = None,
) -> Expr:
    """Parse an expression from a spec file.

    Parameters
    ----------
    text
        The expression text, or a number (not a bool).
    names
        The names allowed as variables; None allows any identifier that is not a
        function name.  ``pi`` and ``e`` always denote the constants.
    path
        Where the expression sits in the spec, for error messages.

    Returns
    -------
    Expr
        The tree, exactly as written (no folding).

    Raises
    ------
    SpecError
        For anything but numbers, names, unary ``+ -``, binary ``+ - * / **``,
        parentheses and calls ``f(x)`` of a function in
        :data:`~spikecert.expr.FUNCTIONS`; for unknown names; for syntax errors,
        texts longer than :data:`MAX_LENGTH` and trees deeper than :data:`MAX_DEPTH`.
    """
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise SpecError(
            "an expression must be a string or a number", path=path, found=text, expected=EXPECTED
        )
    allowed = None if names is None else frozenset(names)
    parser = _Parser(str(text), allowed, path)
    if not isinstance(text, str):
        return parser.number(text)
    if len(text) > MAX_LENGTH:
        raise parser.fail(f"expression is longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        column = (exc.offset or 0) + parser.indent
        raise parser.fail(f"syntax error at column {column}: {exc.msg}") from None
    except (ValueError, RecursionError, MemoryError):
        raise parser.fail("expression cannot be parsed (null bytes or too deeply nested)") from None
    return parser.build(tree.body)
