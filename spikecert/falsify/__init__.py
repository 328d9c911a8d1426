"""Two-sided certificates: the worst case the simulator can find for each certified claim
(issue 10; ``spikecert falsify``).

:func:`falsify` searches what a certificate quantifies over (:class:`SearchSpace`) for the
trajectories closest to its ultimate bound, envelope and dwell time, and returns a
:class:`Falsification` (JSON ``spikecert.falsification``) with, per case and claim, the
attained and certified values and a :class:`Witness` that :func:`replay` (``spikecert
simulate --replay``) runs again.  A witness beyond a certified value is a soundness bug.
"""

from .core import DEFAULT_BUDGET, ENVELOPE_AFTER, LONG_HORIZON_FACTOR, ReplayedClaim, attach, falsify, replay
from .document import (
                       CLAIM_TEXT,
                       FALSIFY_FORMAT,
                       FALSIFY_VERSION,
                       SETTLED_TRANSIENT,
                       CaseFalsification,
                       ClaimResult,
                       Falsification,
                       Witness,
)
from .search import CLAIMS, Measure, measure
from .space import BoundedChannel, Candidate, SearchSpace

__all__ = ["CLAIMS", "CLAIM_TEXT", "DEFAULT_BUDGET", "ENVELOPE_AFTER", "FALSIFY_FORMAT", "FALSIFY_VERSION",
           "LONG_HORIZON_FACTOR", "SETTLED_TRANSIENT", "BoundedChannel", "Candidate", "CaseFalsification",
           "ClaimResult", "Falsification", "Measure", "ReplayedClaim", "SearchSpace", "Witness", "attach", "falsify",
           "measure", "replay"]
