"""A simulated trajectory as a hybrid arc (t, j, x), the form of the MATLAB Hybrid
Equations Toolbox (HyEQ; Sanfelice, Copp and Nanez, ACC 2013).

A hybrid arc is sampled on its hybrid time domain: ``j`` counts the jumps so far, and at
each jump the arc has two consecutive samples with the same ``t``, one with ``j`` (the
state just before the jump) and one with ``j + 1`` (just after).  One jump is one
firing instant of the loop: neurons that fire together (within ``merge_tol``, THEORY
section 1) make one jump, of size J Gamma (J: the links' jump matrix, Gamma: the
signed amplitudes of the neurons that fired).

The flow samples are the simulator's decimated record of the whole state X = (x_p,
x_g, x_f, x_c) (dense output; ``simulate_one(record_state=True)``); the samples at a
jump are the simulator's own states at the jump instant, before and after it
(:attr:`SpikeEvents.x_minus <spikecert.simulate.results.SpikeEvents>` and ``x_plus``),
not re-evaluated from the record.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SpecError
from .results import Trajectory

__all__ = ["HybridArc", "hybrid_arc", "BLOCK_NAMES"]

#: The names of the blocks of X, by the keys of :meth:`~spikecert.model.LoweredLoop.slices`.
BLOCK_NAMES = {"p": "x_p", "g": "x_g", "f": "x_f", "c": "x_c"}

# Sort order of the samples that share (t, j): the state after jump j - 1 first, then a
# flow sample, then the state before jump j (a flow sample never sits on a jump time).
_AFTER, _FLOW, _BEFORE = 0, 1, 2


@dataclass(frozen=True)
class HybridArc:
    """A hybrid arc sampled on its hybrid time domain (HyEQ's ``t``, ``j``, ``x``).

    Attributes
    ----------
    t
        Ordinary time of each sample (N,), nondecreasing.
    j
        Jumps before each sample (N,), int64: nondecreasing by steps of 0 or 1, and a
        step of 1 only between two samples with the same ``t`` (before and after the
        jump).
    x
        The smooth state X = (x_p, x_g, x_f, x_c) at each sample (N x n).
    names
        A name per column of ``x``: ``x_p[1]``, ..., ``x_c[n_c]`` (1-based, as in MATLAB).
    blocks
        ``block name -> slice`` of the columns of ``x`` (``x_p``, ``x_g``, ``x_f``,
        ``x_c``; an absent block is an empty slice).
    """

    t: np.ndarray
    j: np.ndarray
    x: np.ndarray
    names: tuple[str, ...]
    blocks: dict[str, slice]

    @property
    def n_jumps(self) -> int:
        return int(self.j[-1]) if self.j.size else 0

    def jump_indices(self) -> np.ndarray:
        """Index k of the sample just before each jump (sample k + 1 is just after it)."""
        return np.flatnonzero(np.diff(self.j) == 1)

    def block(self, name: str) -> np.ndarray:
        """The columns of one block (``x_p``, ``x_g``, ``x_f`` or ``x_c``)."""
        return self.x[:, self.blocks[name]]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def hybrid_arc(trajectory: Trajectory) -> HybridArc:
    """The trajectory as a hybrid arc (t, j, x) on its hybrid time domain.

    Parameters
    ----------
    trajectory
        A trajectory with the whole state recorded and, when it spikes, its jumps:
        ``simulate_one(..., record_state=True, record_events=True)`` (the figure runs of
        :func:`~spikecert.simulate.run_study` are).

    Returns
    -------
    HybridArc
        The flow samples of the record up to where the trajectory ended, each jump as
        two samples (just before: ``j``, just after: ``j + 1``) at its instant, and the
        final state at ``t_end`` when the record stops earlier (a stopped trajectory).

    Raises
    ------
    SpecError
        When the trajectory lacks the whole-state record or its jump records.
    """
    if trajectory.states is None:
        raise SpecError("has no record of the whole state X (only x_p)", path="trajectory.states",
                        expected="a trajectory from simulate_one(..., record_state=True)")
    if trajectory.spiking and trajectory.events is None:
        raise SpecError("has no jump records", path="trajectory.events",
                        expected="a trajectory from simulate_one(..., record_events=True, record_state=True)")
    states = np.asarray(trajectory.states, float)
    n = states.shape[1]
    t_end = float(trajectory.times[-1] if trajectory.t_end is None else trajectory.t_end)
    reached = np.asarray(trajectory.times) <= t_end
    t_rec, x_rec = np.asarray(trajectory.times, float)[reached], states[reached]
    ev = trajectory.events
    t_ev = np.zeros(0) if ev is None else np.asarray(ev.t, float)
    x_minus = np.zeros((0, n)) if ev is None else np.asarray(ev.x_minus, float)
    x_plus = np.zeros((0, n)) if ev is None else np.asarray(ev.x_plus, float)
    # A record point on a jump instant is the state just before it (the kernel records
    # up to and including the end of a step cut at a jump): the jump's own sample replaces it.
    on_jump = np.isin(t_rec, t_ev)
    t_rec, x_rec = t_rec[~on_jump], x_rec[~on_jump]
    j_rec = np.searchsorted(t_ev, t_rec, side="left")
    n_ev = t_ev.size
    t = np.concatenate([t_rec, t_ev, t_ev])
    j = np.concatenate([j_rec, np.arange(n_ev), np.arange(1, n_ev + 1)]).astype(np.int64)
    kind = np.concatenate([np.full(t_rec.size, _FLOW), np.full(n_ev, _BEFORE), np.full(n_ev, _AFTER)])
    x = np.concatenate([x_rec, x_minus, x_plus]).reshape(-1, n)
    order = np.lexsort((kind, j, t))
    t, j, x = t[order], j[order], x[order]
    if t.size == 0 or t[-1] < t_end:  # the record stops before the end: the final state closes the arc
        t = np.append(t, t_end)
        j = np.append(j, n_ev)
        x = np.vstack([x, np.asarray(trajectory.state_final, float)[None, :]])
    blocks = {BLOCK_NAMES[key]: slice(lo, hi) for key, lo, hi in trajectory.blocks} or {"x": slice(0, n)}
    names = [""] * n
    for block, sl in blocks.items():
        for k in range(sl.start, sl.stop):
            names[k] = f"{block}[{k - sl.start + 1}]"
    return HybridArc(t=_frozen(t), j=_frozen(j), x=_frozen(x), names=tuple(names), blocks=blocks)
