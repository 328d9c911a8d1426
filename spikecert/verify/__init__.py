"""The checker: re-check a certificate from its witnesses, calling no solver (issue 29;
THEORY, "The checker").

:mod:`.rigorous` (enclosures of float matrix expressions, Rump's positive-definiteness
test) and :mod:`.lyapunov` (the LMI, decay and output-gain proofs built on it) are the
trusted part; ``spikecert.verify.claims`` maps each check to its checker; :func:`verify` rebuilds the
loop from the spec and runs them.  No module here imports cvxpy or a solver.
"""

from .claims import ClaimCheck as ClaimCheck
from .core import Verification as Verification
from .core import verify as verify

__all__ = ["ClaimCheck", "Verification", "verify"]

from .._callable import make_callable  # noqa: E402  (spikecert.verify(spec, cert) calls verify(spec, cert))

make_callable(__name__)
