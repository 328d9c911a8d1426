"""Observer-based design from pole lists (spikecert/design.py, THEORY section 5): the gains
against hand-computed characteristic polynomials and python-control's ``acker``/``place``,
the poles of the designed loop, and every refusal with its message."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import control
import numpy as np
import pytest

import spikecert.design as design
from spikecert.design import GAIN_RATIO_MAX, augmented_pair, design_observer_controller, place
from spikecert.errors import DesignError
from spikecert.model import ClosedLoop, Decoder, Encoder, Plant, Signal
from spikecert.tolerances import Tolerances

# Double integrator with one decoder state (hand example):
#   A_cont = [[0, 1, 0], [0, 0, 0], [5, 0, -5]],  B_cont = (0, 1, 0)',  C_cont = (0, 0, 1).
DOUBLE_INTEGRATOR = Plant(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]], C=[[1.0, 0.0]])
DECODER = Decoder(A=[[-5.0]], B=[[5.0]], C=[[1.0]])


def acker(A, B, poles) -> np.ndarray:
    """python-control's Ackermann gain as a 1 x n matrix (it returns a flat array)."""
    return np.atleast_2d(np.asarray(control.acker(A, B, poles), dtype=float))


def sorted_eigs(M: np.ndarray) -> np.ndarray:
    return np.sort_complex(np.linalg.eigvals(M))


def test_augmented_pair_of_the_hand_example():
    A, B, C = augmented_pair(DOUBLE_INTEGRATOR, DECODER)
    np.testing.assert_array_equal(A, [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [5.0, 0.0, -5.0]])
    np.testing.assert_array_equal(B, [[0.0], [1.0], [0.0]])
    np.testing.assert_array_equal(C, [[0.0, 0.0, 1.0]])


def test_augmented_pair_absorbs_kappa_into_b_f():
    A, _, _ = augmented_pair(DOUBLE_INTEGRATOR, DECODER, kappa=np.array([0.5]))
    np.testing.assert_array_equal(A[2], [2.5, 0.0, -5.0])  # B_f kappa C_p


# --------------------------------------------------------------------------- place


def test_place_by_hand():
    """A - B K = [[0, 1], [-k1, -k2]]: s^2 + k2 s + k1 = (s + 1)(s + 2) gives K = (2, 3)."""
    K = place(DOUBLE_INTEGRATOR.A, DOUBLE_INTEGRATOR.B, [-1, -2], what="test")
    np.testing.assert_allclose(K, [[2.0, 3.0]], rtol=1e-12)
    np.testing.assert_allclose(K, acker(DOUBLE_INTEGRATOR.A, DOUBLE_INTEGRATOR.B, [-1, -2]), rtol=1e-12)


def test_place_complex_pair():
    """(s + 1)^2 + 4 = s^2 + 2 s + 5: K = (5, 2)."""
    K = place(DOUBLE_INTEGRATOR.A, DOUBLE_INTEGRATOR.B, [-1 + 2j, -1 - 2j], what="test")
    np.testing.assert_allclose(K, [[5.0, 2.0]], rtol=1e-12)


def test_place_multi_input_matches_python_control_and_hits_the_poles():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    poles = [-1.0, -2.0, -3.0 + 1.0j, -3.0 - 1.0j]
    K = place(A, B, poles, what="test")
    np.testing.assert_allclose(sorted_eigs(A - B @ K), np.sort_complex(poles), rtol=1e-9)
    np.testing.assert_allclose(K, control.place(A, B, poles), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(("A", "B", "poles", "message"), [
    (np.diag([-1.0, 2.0]), np.array([[1.0], [1.0]]), [-1.0],
     "x: 1 poles given for a pair of order 2; give exactly 2"),
    (np.diag([-1.0, 2.0]), np.array([[1.0], [1.0]]), [-1.0, -1.0],
     "x: a pole is repeated 2 times but the pair has only 1 independent inputs; use distinct poles"),
    (np.diag([-1.0, 2.0]), np.array([[1.0], [1.0]]), [-1.0 + 1.0j, -2.0],
     "x: pole placement failed: Complex poles must come with their conjugates"),
])
def test_place_refuses_pole_lists_it_cannot_achieve(A, B, poles, message):
    with pytest.raises(DesignError, match="^" + re.escape(message) + "$"):
        place(A, B, poles, what="x")


def test_place_refuses_an_uncontrollable_mode_naming_it():
    """[A - 2 I, B] = [[-3, 0, 1], [0, 0, 0]] has sigma_min = 0 at lambda = 2; the threshold is
    rank_rel * max(1, ||[A, B]||) = 1e-8 * 2."""
    with pytest.raises(DesignError, match=r"^x: mode lambda = 2\+0j is uncontrollable \(PBH smallest singular "
                                          r"value 0 <= 2e-08\); poles cannot be placed\. Either change") as info:
        place(np.diag([-1.0, 2.0]), np.array([[1.0], [0.0]]), [-1.0, -2.0], what="x")
    assert "or give an LTI controller" in str(info.value)


def test_place_refuses_the_huge_gains_of_a_nearly_uncontrollable_pair():
    """B = (1, 1e-6)': rank full (sigma_min ~ 1e-6 > 2e-8) but ||B K|| is about 1e6 (||A|| + max|pole|)."""
    A, B = np.diag([-1.0, 2.0]), np.array([[1.0], [1e-6]])
    with pytest.raises(DesignError, match=r"^x: the placement needs \|\|B K\|\| = 1e\+06 x \(\|\|A\|\| \+ "
                                          r"max\|pole\|\) > 1e\+03: a mode is nearly uncontrollable"):
        place(A, B, [-1.0, -2.0], what="x")
    # the same pair is accepted when the ratio is allowed (the check is the refusal, not the rank test)
    K = acker(A, B, [-1.0, -2.0])
    ratio = np.linalg.norm(B @ K, 2) / (np.linalg.norm(A, 2) + 2.0)
    assert 1e5 < ratio < 1e7 and ratio > GAIN_RATIO_MAX


def test_place_checks_the_achieved_poles(monkeypatch):
    """A placement routine returning a slightly wrong gain is caught by the pole check."""
    A, B = DOUBLE_INTEGRATOR.A, DOUBLE_INTEGRATOR.B
    monkeypatch.setattr(design, "place_poles", lambda *a, **k: SimpleNamespace(gain_matrix=np.array([[2.0, 3.01]])))
    with pytest.raises(DesignError, match=r"^x: achieved poles \[.*\] miss the requested ones by [0-9.e+-]+ "
                                          r"\(relative\); the pair is close to uncontrollable$") as info:
        place(A, B, [-1.0, -2.0], what="x")
    miss = float(re.search(r"by ([0-9.e+-]+) \(relative\)", str(info.value)).group(1))
    # s^2 + 3.01 s + 2 has the roots -0.99019 and -2.01981: misses 0.0098 / 1 and 0.0198 / 2
    roots = np.sort(np.roots([1.0, 3.01, 2.0]))
    assert miss == pytest.approx(max(abs(roots[1] + 1.0), abs(roots[0] + 2.0) / 2.0), rel=1e-2)


def test_place_pole_check_tolerance_is_the_named_one(monkeypatch):
    A, B = DOUBLE_INTEGRATOR.A, DOUBLE_INTEGRATOR.B
    monkeypatch.setattr(design, "place_poles", lambda *a, **k: SimpleNamespace(gain_matrix=np.array([[2.0, 3.01]])))
    K = place(A, B, [-1.0, -2.0], what="x", tol=Tolerances(placement_rel=2e-2))  # a 1 % miss is allowed
    np.testing.assert_array_equal(K, [[2.0, 3.01]])


# --------------------------------------------------------------------------- design_observer_controller


def test_design_on_the_plant_by_hand():
    """State feedback on (A_p, B_p): K = -(2, 3), padded with 0 for the decoder state.
    Observer on (A_cont, C_cont): det(sI - A_cont + L C_cont) = s^3 + (5 + l3) s^2 + 5 l1 s + 5 l2
    = (s + 3)(s + 4)(s + 6) = s^3 + 13 s^2 + 54 s + 72 gives L = (10.8, 14.4, 8)'."""
    ctrl = design_observer_controller(DOUBLE_INTEGRATOR, DECODER, [-1, -2], [-3, -4, -6])
    np.testing.assert_allclose(ctrl.K, [[-2.0, -3.0, 0.0]], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ctrl.L, [[10.8], [14.4], [8.0]], rtol=1e-10)
    A, _, C = augmented_pair(DOUBLE_INTEGRATOR, DECODER)
    np.testing.assert_allclose(ctrl.L, acker(A.T, C.T, [-3, -4, -6]).T, rtol=1e-10)
    assert ctrl.design["state_feedback_on"] == "plant"
    # A_cont + B_cont K_cont keeps the decoder pole -5 next to the placed ones
    np.testing.assert_allclose(np.sort_complex(ctrl.design["achieved_state_poles"]), [-5, -2, -1], rtol=1e-10)
    np.testing.assert_allclose(np.sort_complex(ctrl.design["achieved_observer_poles"]), [-6, -4, -3], rtol=1e-9)
    assert ctrl.design["state_poles"] == [-1, -2] and ctrl.design["observer_poles"] == [-3, -4, -6]
    assert "place_poles" in ctrl.design["algorithm"]


def test_design_on_the_augmented_pair_by_hand():
    """det(sI - A_cont - B_cont K) = s^3 + (5 - k2) s^2 - (5 k2 + k1) s - 5 (k1 + k3)
    = (s + 1)(s + 2)(s + 3) gives K = (-6, -1, 4.8); Ackermann (single input) agrees."""
    ctrl = design_observer_controller(DOUBLE_INTEGRATOR, DECODER, [-1, -2, -3], [-3, -4, -6])
    np.testing.assert_allclose(ctrl.K, [[-6.0, -1.0, 4.8]], rtol=1e-10)
    A, B, _ = augmented_pair(DOUBLE_INTEGRATOR, DECODER)
    np.testing.assert_allclose(ctrl.K, -acker(A, B, [-1, -2, -3]), rtol=1e-10)
    assert ctrl.design["state_feedback_on"] == "augmented"


def test_design_passes_u0_and_the_nonlinearity_flag():
    ctrl = design_observer_controller(DOUBLE_INTEGRATOR, DECODER, [-1, -2], [-3, -4, -6], u0=[0.5],
                                      copy_nonlinearity=False)
    np.testing.assert_array_equal(ctrl.u0, [0.5])
    assert ctrl.copy_nonlinearity is False


def test_designed_loop_has_the_separation_principle_spectrum():
    """Sigma_cont of the designed loop (model.linear_blocks) has eig(A_cont + B_cont K_cont)
    together with eig(A_cont - L C_cont) (THEORY section 5)."""
    ctrl = design_observer_controller(DOUBLE_INTEGRATOR, DECODER, [-1, -2], [-3, -4, -6])
    loop = ClosedLoop(plant=DOUBLE_INTEGRATOR, encoder=Encoder(thresholds=[[0.01, 0.01]]), decoder=DECODER,
                      controller=ctrl, noise=Signal.zero(1), disturbance=Signal.zero(0))
    eigs = sorted_eigs(loop.lower().linear_blocks()["A"])
    np.testing.assert_allclose(eigs.real, [-6, -5, -4, -3, -2, -1], rtol=1e-8)
    np.testing.assert_allclose(eigs.imag, 0.0, atol=1e-7)


def test_design_with_kappa_places_the_poles_of_the_gain_absorbed_pair():
    kappa = np.array([2.0])
    ctrl = design_observer_controller(DOUBLE_INTEGRATOR, DECODER, [-1, -2, -3], [-3, -4, -6], kappa=kappa)
    A, B, C = augmented_pair(DOUBLE_INTEGRATOR, DECODER, kappa)
    np.testing.assert_allclose(sorted_eigs(A + B @ ctrl.K).real, [-3, -2, -1], rtol=1e-9)
    np.testing.assert_allclose(sorted_eigs(A - ctrl.L @ C).real, [-6, -4, -3], rtol=1e-9)
    A1, B1, _ = augmented_pair(DOUBLE_INTEGRATOR, DECODER)
    assert not np.allclose(sorted_eigs(A1 + B1 @ ctrl.K), [-3, -2, -1])  # kappa does change the design


def test_multi_output_observer_matches_python_control_place():
    """Cart-pendulum (two outputs): the observer gain is not unique; it is scipy's YT solution,
    which python-control's place also returns, and it places the poles."""
    m, M, l, g = 0.1, 1.0, 0.5, 9.81
    plant = Plant(A=[[0, 1, 0, 0], [0, 0, -m * g / M, 0], [0, 0, 0, 1], [0, 0, (M + m) * g / (M * l), 0]],
                  B=[[0], [1 / M], [0], [-1 / (M * l)]], C=[[1, 0, 0, 0], [0, 0, 1, 0]])
    decoder = Decoder(A=-np.diag([10.0, 12.0]), B=np.diag([10.0, 12.0]), C=np.eye(2))
    state, observer = [-2, -3, -4, -5, -6, -7], [-8, -9, -10, -11, -12, -13]
    ctrl = design_observer_controller(plant, decoder, state, observer)
    A, B, C = augmented_pair(plant, decoder)
    np.testing.assert_allclose(sorted_eigs(A + B @ ctrl.K).real, sorted(state), rtol=1e-7)
    np.testing.assert_allclose(sorted_eigs(A - ctrl.L @ C).real, sorted(observer), rtol=1e-7)
    np.testing.assert_allclose(ctrl.L, control.place(A.T, C.T, observer).T, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(ctrl.K, -acker(A, B, state), rtol=1e-6)  # one input: unique


@pytest.mark.parametrize(("state", "observer", "message"), [
    ([-1], [-3, -4, -6],
     "state feedback: 1 poles given; give n_p = 2 (plant only) or n_p + n_f = 3 (augmented pair)"),
    ([-1, -2, -3, -4], [-3, -4, -6],
     "state feedback: 4 poles given; give n_p = 2 (plant only) or n_p + n_f = 3 (augmented pair)"),
    ([-1, -2], [-3, -4], "observer (A_cont, C_cont): 2 poles given for a pair of order 3; give exactly 3"),
    ([-1, -1], [-3, -4, -6], "state feedback (A_p, B_p): a pole is repeated 2 times but the pair has only 1 "
                             "independent inputs; use distinct poles"),
])
def test_design_refuses_wrong_pole_lists_naming_the_pair(state, observer, message):
    with pytest.raises(DesignError, match="^" + re.escape(message) + "$"):
        design_observer_controller(DOUBLE_INTEGRATOR, DECODER, state, observer)


UNOBSERVABLE = Plant(A=[[-1.0, 0.0], [0.0, 2.0]], B=[[1.0], [1.0]], C=[[1.0, 0.0]])  # C_p does not see x_2


def test_design_refuses_an_unobservable_mode_naming_it():
    """The unstable mode lambda = 2 of the plant is invisible in y, hence in y_hat: no observer."""
    with pytest.raises(DesignError, match=r"^observer \(A_cont, C_cont\): mode lambda = 2\+0j .*PBH smallest "
                                          r"singular value 0 <= "):
        design_observer_controller(UNOBSERVABLE, DECODER, [-1, -2], [-3, -4, -6])


def test_observer_refusal_says_unobservable():
    """The observer is placed through the dual pair, but its refusal is about (A_cont, C_cont):
    unobservable, observable from y_hat, detectable; never 'uncontrollable' or 'reachable'."""
    with pytest.raises(DesignError) as info:
        design_observer_controller(UNOBSERVABLE, DECODER, [-1, -2], [-3, -4, -6])
    text = str(info.value)
    assert text.startswith("observer (A_cont, C_cont): mode lambda = 2+0j is unobservable (PBH smallest singular "
                           "value 0 <= ")
    assert text.endswith("poles cannot be placed. Either change the decoder/plant so that the mode is observable "
                         "from y_hat (e.g. distinct decoder eigenvalues per output, or a plant output that sees it) "
                         "or, if the mode is stable (the pair is then still detectable), give an LTI controller; an "
                         "unstable unobservable mode makes the pair undetectable, which no controller driven by "
                         "y_hat can stabilize.")
    assert "uncontrollable" not in text and "reachable" not in text


def test_place_observer_is_place_on_the_dual_pair():
    A, _, C = augmented_pair(DOUBLE_INTEGRATOR, DECODER)
    L = design.place_observer(A, C, [-3, -4, -6], what="x")
    np.testing.assert_allclose(L, place(A.T, C.T, [-3, -4, -6], what="x").T, rtol=1e-12)
    np.testing.assert_allclose(sorted_eigs(A - L @ C).real, [-6, -4, -3], rtol=1e-9)


@pytest.mark.parametrize(("A", "C", "poles", "message"), [
    (np.diag([-1.0, 2.0]), np.array([[1.0, 1.0]]), [-1.0, -1.0],
     "x: a pole is repeated 2 times but the pair has only 1 independent outputs; use distinct poles"),
])
def test_place_observer_words_its_refusals_for_outputs(A, C, poles, message):
    with pytest.raises(DesignError, match="^" + re.escape(message) + "$"):
        design.place_observer(A, C, poles, what="x")


def test_place_observer_refuses_the_huge_gains_of_a_nearly_unobservable_pair():
    """C = (1, 1e-6): observable (sigma_min ~ 1e-6) but ||L C|| is about 1e6 (||A|| + max|pole|)."""
    A, C = np.diag([-1.0, 2.0]), np.array([[1.0, 1e-6]])
    with pytest.raises(DesignError, match=r"^x: the placement needs \|\|L C\|\| = 1e\+06 x \(\|\|A\|\| \+ "
                                          r"max\|pole\|\) > 1e\+03: a mode is nearly unobservable \(e\.g\. nearly "
                                          r"equal decoder eigenvalues per output\)"):
        design.place_observer(A, C, [-1.0, -2.0], what="x")


def test_place_observer_checks_the_achieved_poles(monkeypatch):
    A, C = DOUBLE_INTEGRATOR.A, np.array([[1.0, 0.0]])
    monkeypatch.setattr(design, "place_poles", lambda *a, **k: SimpleNamespace(gain_matrix=np.array([[3.01, 2.0]])))
    with pytest.raises(DesignError, match=r"^x: achieved poles \[.*\] miss the requested ones by [0-9.e+-]+ "
                                          r"\(relative\); the pair is close to unobservable$"):
        design.place_observer(A, C, [-1.0, -2.0], what="x")


def test_design_refuses_an_overflowing_augmented_pair():
    plant = Plant(A=[[1e300]], B=[[1.0]], C=[[1e300]])
    decoder = Decoder(A=[[-1.0]], B=[[1e10]], C=[[1.0]])
    with pytest.raises(DesignError, match=r"^the augmented matrices A_cont = .* overflow float64; rescale"):
        design_observer_controller(plant, decoder, [-1], [-2, -3])


def test_scipy_signal_is_loaded_only_by_a_placement():
    """scipy.signal (and the scipy.stats it loads, about 0.6 s) is imported when poles are
    placed, not by reading or certifying a spec whose controller is given by its matrices
    (issue 28)."""
    code = ("import sys; from spikecert.certify import certify; "
            "certify('tests/certify/specs/resonant_weak_feedback.toml'); "
            "print(sorted(m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules)); "
            "import numpy as np; from spikecert.design import place; place(np.zeros((1, 1)), np.ones((1, 1)), [-1.0],"
            " what='x'); print(sorted(m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules))")
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root).stdout
    assert out.split("\n")[:2] == ["[]", "['scipy.signal', 'scipy.stats']"]
