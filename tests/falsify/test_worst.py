"""The closed-form worst-case signals: the time-reversed kernel sign attains the
peak-to-peak gain of the linear part, and nothing admissible exceeds it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import expm

from spikecert.expr import parse_expr
from spikecert.falsify import worst
from spikecert.falsify.space import Candidate, SearchSpace
from spikecert.falsify.worst import _switches, kernel_sign_candidates, peak_directions, peak_seeds, sign_pattern_text
from spikecert.simulate import simulate_one


def test_sign_pattern_switches_where_asked():
    text = sign_pattern_text(2.0, -1.0, np.array([1.0, 3.0]))
    expr = parse_expr(text, names=("t",))
    values = [expr.evaluate({"t": t}) for t in (0.5, 2.0, 4.0)]
    assert values == pytest.approx([-2.0, 2.0, -2.0], rel=1e-6)


def test_switches_are_the_sign_changes():
    ts = np.linspace(0, 10, 10001)
    sign0, cross = _switches(np.cos(ts), ts)
    assert sign0 == 1.0
    assert cross == pytest.approx(np.pi / 2 + np.pi * np.arange(3), abs=1e-6)


@pytest.mark.parametrize("horizon", [4.0, 8.0])
def test_the_kernel_sign_witness_attains_the_peak_to_peak_gain(bounded, horizon):
    study, _ = bounded
    loop = study.loops[0]
    space = SearchSpace.of(study)
    blocks = loop.lower().linear_blocks()
    A, C = blocks["A"], blocks["C_xp"]
    B = np.column_stack([blocks["B_w"][:, 0], blocks["B_d"][:, 0]])
    W = np.array([ch.bound for ch in space.channels])
    # sup over admissible signals of x_p,1(T) from rest: sum_j W_j int_0^T |h_1j|.
    gain = sum(W[j] * quad(lambda s, j=j: abs((C[0] @ expm(A * s) @ B[:, j])), 0, horizon, limit=400)[0]
               for j in range(2))
    cands = kernel_sign_candidates(loop, space.channels, Candidate(x_p0=np.zeros(2)), horizon)
    assert len(cands) == 2 * C.shape[0]
    cand = cands[0]  # component 1, positive sign
    tr = simulate_one(cand.loop(loop, space.channels), cand.x_p0, 0.0, 0.0, horizon, (0.0, horizon),
                      continuous=True, n_record=3)
    x_T = float(tr.state_final[0])
    assert x_T <= gain * (1 + 1e-6)  # nothing admissible exceeds the peak-to-peak gain
    assert x_T >= 0.97 * gain  # the witness attains it (up to the tanh smoothing of the switches)
    neg = cands[1]
    tr = simulate_one(neg.loop(loop, space.channels), neg.x_p0, 0.0, 0.0, horizon, (0.0, horizon),
                      continuous=True, n_record=3)
    assert float(tr.state_final[0]) == pytest.approx(-x_T, rel=1e-6)


def test_the_dwell_time_seeds_compute_the_exponentials_once_for_every_row(cart, monkeypatch):
    """peak_seeds forms exp(A t_0) and exp(A dt) once, not per encoded row; the seeds are
    bit for bit those of each row's own peak_directions."""
    study, _ = cart
    loop = study.spiking_cases[0].loop
    space = SearchSpace.of(study)
    low = loop.lower()
    A = low.linear_blocks()["A"]
    rows = np.vstack([lk.rows for lk in low.spiking])
    assert rows.shape[0] >= 2
    ts = np.linspace(0.0, 5.0, worst.SEED_TIMES)
    want = [space.encode(space.radius * d) for r in rows for d in peak_directions(A, r[None, :], ts)]
    calls = []

    def counted(M):
        calls.append(M)
        return expm(M)

    monkeypatch.setattr(worst, "expm", counted)
    got = peak_seeds(space, loop, "dwell_time", None, 0.0, 5.0)
    assert len(calls) == 2  # exp(A t_0) and the step, for all the rows
    assert len(got) == len(want) == 2 * rows.shape[0]
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
