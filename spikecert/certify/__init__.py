"""Certification: the checks of THEORY section 3 and the bounds of sections 2 and 4."""

from .core import CHECK_IDS as CHECK_IDS
from .core import certify as certify
from .result import BoundEntry as BoundEntry
from .result import Certificate as Certificate
from .result import CheckResult as CheckResult

__all__ = ["CHECK_IDS", "certify", "BoundEntry", "Certificate", "CheckResult"]

from .._callable import make_callable  # noqa: E402  (spikecert.certify(loop) calls certify(loop))

make_callable(__name__)
