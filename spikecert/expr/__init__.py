"""The expression language of spec files: safe parsing, evaluation, analysis, compilation.

Spec files hold formulas as strings (``"-a*sin(z1 + x1s)"``).  They are data: the
parser reads them with :func:`ast.parse` and a strict whitelist into an immutable tree
of :class:`Expr` nodes and never evaluates Python code.  The tree can be evaluated,
differentiated, bounded over a box (interval arithmetic), recognised as a sum of
sinusoids, printed back to source and compiled to a postfix program for the numba
interpreter.

This package is the ground floor: spec, model, certify and simulate all import it,
and it imports none of them (only :mod:`spikecert.errors`).

Modules
-------
:mod:`~spikecert.expr.arithmetic`
    The functions, constants and operators, with IEEE semantics.
:mod:`~spikecert.expr.nodes`
    The tree, evaluation, substitution, simplifying constructors, source text.
:mod:`~spikecert.expr.parser`
    :func:`parse_expr`, the safe AST-based parser.
:mod:`~spikecert.expr.interval`
    Outward-rounded interval arithmetic, :func:`interval_sup_abs`.
:mod:`~spikecert.expr.derivative`
    Symbolic differentiation.
:mod:`~spikecert.expr.sinusoids`
    Recognition of sums of sinusoids.
:mod:`~spikecert.expr.bytecode`
    :data:`OPCODES` and the compiler behind :meth:`Expr.to_program`.
:mod:`~spikecert.expr.interpreter`
    The numba interpreter (``run_program``, ``run_packed``, ``pack_programs``,
    ``program_stack_depth``).  Not imported here, so that ``import spikecert.expr``
    does not import numba; import it as ``spikecert.expr.interpreter``.

Numeric semantics
-----------------
:meth:`Expr.evaluate` uses IEEE float64 arithmetic and the C library functions
behind :mod:`math` (the same ones numba calls), so compiled programs return the
same numbers.  Where :mod:`math` raises (``log(0)``, ``1/0``, overflow, ``sin(inf)``)
the IEEE value is returned instead (``-inf``, ``inf``, ``nan``), exactly as numpy
and the compiled program do.  Nothing raises for a numeric reason.
"""

from .arithmetic import CONSTANTS as CONSTANTS
from .arithmetic import FUNCTIONS as FUNCTIONS
from .arithmetic import apply_binary as apply_binary
from .arithmetic import apply_function as apply_function
from .bytecode import OPCODES as OPCODES
from .interval import interval_sup_abs as interval_sup_abs
from .nodes import BinOp as BinOp
from .nodes import Call as Call
from .nodes import Const as Const
from .nodes import Expr as Expr
from .nodes import Neg as Neg
from .nodes import Var as Var
from .parser import MAX_DEPTH as MAX_DEPTH
from .parser import MAX_LENGTH as MAX_LENGTH
from .parser import parse_expr as parse_expr

__all__ = [
    "FUNCTIONS",
    "CONSTANTS",
    "OPCODES",
    "MAX_LENGTH",
    "MAX_DEPTH",
    "Expr",
    "Const",
    "Var",
    "Neg",
    "Call",
    "BinOp",
    "parse_expr",
    "interval_sup_abs",
    "apply_function",
    "apply_binary",
]
