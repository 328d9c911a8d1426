"""The kernels' numba flags (spikecert/simulate/_kernels.py, "Performance notes"; issue 13).

The kernels are compiled with numba's private ``_nrt=False`` (no reference counting of
the arrays they borrow): measured on numba 0.68.1, the cart-pendulum simulation takes about
twice the CPU time without it (CONTRIBUTING.md, "Performance notes").  The flag is not public API, so these tests pin
what it does on the installed numba, and pyproject.toml bounds numba below the next
minor release: a numba that drops or changes the flag fails here, not in a user's run.
"""

from __future__ import annotations

import numba
import numpy as np

from spikecert.simulate import _kernels as K


def test_the_kernels_are_compiled_without_reference_counting():
    assert K._JIT["_nrt"] is False and K._INLINE["_nrt"] is False
    assert K._JIT["nogil"] is True and K._JIT["cache"] is True


def _llvm(**options) -> str:
    """The LLVM IR of a loop calling a helper on a borrowed array, compiled with ``options``."""

    def helper(a, i):
        return a[i] * 2.0

    jitted = numba.njit(**options)(helper)

    def outer(a):
        s = 0.0
        for i in range(a.shape[0]):
            s += jitted(a, i)
        return s

    compiled = numba.njit(**options)(outer)
    assert compiled(np.ones(3)) == 6.0
    return "".join(compiled.inspect_llvm().values())


def test_numba_honours_the_private_nrt_flag():
    """With the kernels' options (uncached) the code makes no call into numba's runtime
    (no NRT_incref/NRT_decref); without ``_nrt=False`` it does, so the check can fail."""
    options = {k: v for k, v in K._JIT.items() if k != "cache"}
    assert "NRT_" not in _llvm(**options)
    del options["_nrt"]
    assert "NRT_incref" in _llvm(**options)
