"""A numba interpreter for compiled expression programs.

:meth:`Expr.to_program <spikecert.expr.Expr.to_program>` compiles an expression to
postfix code: int64 pairs ``(opcode, argument)`` (opcodes in
:data:`spikecert.expr.OPCODES`) plus a float64 constant table.  The interpreter here
evaluates such a program on a value vector without allocating, so simulation kernels
can evaluate spec formulas (inputs, nonlinearities) in compiled loops.  Arithmetic
follows IEEE (``1/0`` is ``inf``), like :meth:`Expr.evaluate
<spikecert.expr.Expr.evaluate>`.

This is the one module of :mod:`spikecert.expr` that imports numba; the package does
not import it, so loading a spec stays free of numba.  The kernels are compiled with
``cache=True``, in the user cache directory of :func:`spikecert._jit.cache_dir` (or the
user's ``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._jit import njit
from .bytecode import OPCODES

__all__ = ["run_program", "run_packed", "program_stack_depth", "pack_programs"]

_CONST = OPCODES["const"]
_VAR = OPCODES["var"]
_ADD = OPCODES["+"]
_SUB = OPCODES["-"]
_MUL = OPCODES["*"]
_DIV = OPCODES["/"]
_POW = OPCODES["**"]
_NEG = OPCODES["neg"]
_SIN = OPCODES["sin"]
_COS = OPCODES["cos"]
_TAN = OPCODES["tan"]
_EXP = OPCODES["exp"]
_LOG = OPCODES["log"]
_SQRT = OPCODES["sqrt"]
_TANH = OPCODES["tanh"]
_SINH = OPCODES["sinh"]
_COSH = OPCODES["cosh"]
_ATAN = OPCODES["atan"]
_ABS = OPCODES["abs"]
_BINARY = frozenset((_ADD, _SUB, _MUL, _DIV, _POW))
_MAX_OPCODE = max(OPCODES.values())


@njit(cache=True, nogil=True, error_model="numpy")
def _execute(code, start, stop, consts, const_base, v, stack):
    sp = 0
    for pc in range(start, stop, 2):
        op = code[pc]
        arg = code[pc + 1]
        if op == _CONST:
            stack[sp] = consts[const_base + arg]
            sp += 1
        elif op == _VAR:
            stack[sp] = v[arg]
            sp += 1
        elif op <= _POW:  # the binary opcodes are _ADD.._POW, right after _VAR
            sp -= 1
            a = stack[sp - 1]
            b = stack[sp]
            if op == _ADD:
                r = a + b
            elif op == _SUB:
                r = a - b
            elif op == _MUL:
                r = a * b
            elif op == _DIV:
                r = a / b
            else:
                r = a**b
            stack[sp - 1] = r
        else:
            x = stack[sp - 1]
            if op == _NEG:
                r = -x
            elif op == _SIN:
                r = math.sin(x)
            elif op == _COS:
                r = math.cos(x)
            elif op == _TAN:
                r = math.tan(x)
            elif op == _EXP:
                r = math.exp(x)
            elif op == _LOG:
                r = math.log(x)
            elif op == _SQRT:
                r = math.sqrt(x)
            elif op == _TANH:
                r = math.tanh(x)
            elif op == _SINH:
                r = math.sinh(x)
            elif op == _COSH:
                r = math.cosh(x)
            elif op == _ATAN:
                r = math.atan(x)
            else:
                r = math.fabs(x)
            stack[sp - 1] = r
    return stack[0]


@njit(cache=True, nogil=True)
def run_program(code, consts, v, stack):
    """Evaluate one program.

    Parameters
    ----------
    code : ndarray of int64
        Instructions from :meth:`~spikecert.expr.Expr.to_program`; assumed
        valid (check once with :func:`program_stack_depth`).
    consts : ndarray of float64
        The program's constants.
    v : ndarray of float64
        Variable values, indexed by the slots the program was compiled with.
    stack : ndarray of float64
        Scratch space of length at least ``program_stack_depth(code)``.

    Returns
    -------
    float
        The value of the expression.
    """
    return _execute(code, 0, code.shape[0], consts, 0, v, stack)


@njit(cache=True, nogil=True)
def run_packed(k, code_all, code_off, consts_all, const_off, v, stack):
    """Evaluate program `k` of a :func:`pack_programs` bundle (see :func:`run_program`)."""
    return _execute(code_all, code_off[k], code_off[k + 1], consts_all, const_off[k], v, stack)


def program_stack_depth(code: np.ndarray) -> int:
    """The largest stack a program needs; also checks that it is well formed.

    Raises
    ------
    ValueError
        If the code is not a sequence of ``(opcode, argument)`` pairs leaving
        exactly one value on the stack.
    """
    code = np.asarray(code)
    if code.ndim != 1 or code.shape[0] % 2 or code.dtype != np.int64:
        raise ValueError("program code must be a 1-d int64 array of (opcode, argument) pairs")
    depth = deepest = 0
    for pc in range(0, code.shape[0], 2):
        op, arg = int(code[pc]), int(code[pc + 1])
        if not 0 <= op <= _MAX_OPCODE or arg < 0:
            raise ValueError(f"bad instruction ({op}, {arg}) at position {pc}")
        needed, change = (0, 1) if op in (_CONST, _VAR) else (2, -1) if op in _BINARY else (1, 0)
        if depth < needed:
            raise ValueError(f"stack underflow at position {pc}")
        depth += change
        deepest = max(deepest, depth)
    if depth != 1:
        raise ValueError(f"program leaves {depth} values on the stack instead of 1")
    return deepest


def pack_programs(
    programs: Sequence[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Concatenate programs so a kernel can run any of them with :func:`run_packed`.

    Returns
    -------
    code_all, code_offsets, consts_all, const_offsets, max_depth
        Program ``k`` is ``code_all[code_offsets[k]:code_offsets[k + 1]]`` with
        constants ``consts_all[const_offsets[k]:const_offsets[k + 1]]``;
        ``max_depth`` is the stack length that suffices for all of them.
    """
    depths = [program_stack_depth(code) for code, _ in programs]
    for k, (code, consts) in enumerate(programs):
        const_args = code[1::2][code[0::2] == _CONST]
        if const_args.size and const_args.max() >= len(consts):
            raise ValueError(f"program {k} refers to a constant it does not have")
    code_offsets = np.cumsum([0] + [len(code) for code, _ in programs], dtype=np.int64)
    const_offsets = np.cumsum([0] + [len(consts) for _, consts in programs], dtype=np.int64)
    code_all = np.concatenate([np.empty(0, np.int64)] + [code for code, _ in programs])
    consts_all = np.concatenate([np.empty(0, np.float64)] + [c for _, c in programs])
    return (
        code_all.astype(np.int64),
        code_offsets,
        consts_all.astype(np.float64),
        const_offsets,
        max(depths, default=0),
    )
