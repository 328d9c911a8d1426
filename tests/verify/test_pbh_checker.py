"""The checkers of checks 5 and 6 (the PBH tests): a pass is verified only when a gain
(or an output injection) with a proven Lyapunov witness exists; a certificate that claims
a pass for a pair with an unreachable unstable mode is refused, naming the pair."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from spikecert.certify.result import CheckResult
from spikecert.verify.claims import CHECKERS


def _claimed(check_id: str) -> CheckResult:
    return CheckResult(id=check_id, title="", status="pass", margin=0.5, detail="", condition="")


#: x1' = x1 (unstable, out of reach of u and unseen by y), x2' = -x2 + u, y = x2
UNREACHABLE = SimpleNamespace(A_p=np.diag([1.0, -1.0]), B_p=np.array([[0.0], [1.0]]), C_p=np.array([[0.0, 1.0]]))
#: the same with the unstable mode reached and seen
REACHED = SimpleNamespace(A_p=np.array([[1.0, 1.0], [0.0, -1.0]]), B_p=np.array([[0.0], [1.0]]),
                          C_p=np.array([[1.0, 0.0]]))


@pytest.mark.parametrize("check_id, says", [("plant_stabilizable", "(A_p, B_p) could not be proven stabilizable"),
                                            ("plant_detectable", "(A_p, C_p) could not be proven detectable")])
def test_a_pass_claimed_for_an_unreachable_unstable_mode_is_refused(check_id, says):
    c = CHECKERS[check_id](UNREACHABLE, _claimed(check_id), {}, "sensor")
    assert c.status == "failed" and says in c.detail


@pytest.mark.parametrize("check_id", ["plant_stabilizable", "plant_detectable"])
def test_a_reachable_and_seen_unstable_mode_verifies(check_id):
    c = CHECKERS[check_id](REACHED, _claimed(check_id), {}, "sensor")
    assert c.status == "verified" and "proven Hurwitz" in c.detail


def test_the_augmented_pair_is_the_loops():
    A, B, C = np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]), np.array([[0.0, 1.0]])
    low = SimpleNamespace(augmented_pair=lambda: (A, B, C))
    c = CHECKERS["augmented_stabilizable"](low, _claimed("augmented_stabilizable"), {}, "sensor")
    assert c.status == "failed" and "the augmented (A, B)" in c.detail
