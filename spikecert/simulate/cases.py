"""How the simulator runs one certified case: its certified dwell time, the Zeno guard
sized from it, and the work of a run estimated from the certified spike rates.

The cases themselves (:class:`spikecert.cases.Case`), their labels and their bounds
(:meth:`spikecert.certify.Certificate.bound`) are shared by every stage.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SpecError

if TYPE_CHECKING:  # pragma: no cover
    from ..certify import BoundEntry

__all__ = ["ZENO_GUARD_SAFETY", "DEFAULT_MAX_WORK", "WorkEstimate", "certified_dwell_time", "certified_rates",
           "check_work", "estimate_work", "guard_rate", "short_number"]

#: The Zeno guard of a case with a certified dwell time d_k (per neuron) is at least
#: this factor times the certified maximal rate max_k 1/d_k (THEORY 3.9).
ZENO_GUARD_SAFETY = 4.0


def certified_dwell_time(bound: BoundEntry | None) -> np.ndarray | None:
    """The certified minimum inter-spike time valid from t = 0 (n_y x 2), or None when
    the bound has none or it is not a positive number for every neuron (``inf`` = a
    neuron that cannot fire is allowed)."""
    if bound is None or bound.dwell_time_from_t0 is None:
        return None
    try:
        arr = np.asarray(bound.dwell_time_from_t0, dtype=float)
    except (TypeError, ValueError):
        return None
    if arr.size == 0 or np.any(np.isnan(arr)) or np.any(arr <= 0):
        return None
    return arr


def guard_rate(default: float, bound: BoundEntry | None) -> float:
    """The Zeno guard rate (spikes/s per neuron) of one case: ``default``, raised to
    ``ZENO_GUARD_SAFETY`` times the certified maximal rate when the certificate has a
    dwell time; a certified loop can then never trip it (it fires at most t/d + 1 times
    by t, and the guard allows rate t + burst, burst >= 1)."""
    d = certified_dwell_time(bound)
    if d is None:
        return float(default)
    rate = float(np.max(1.0 / d))
    return max(float(default), ZENO_GUARD_SAFETY * rate) if math.isfinite(rate) else float(default)


def certified_rates(bound: BoundEntry | None) -> np.ndarray | None:
    """Per neuron (n_y x 2), the certified spike rate (spikes/s): ``max_spike_rate``
    (once the transient has decayed) where it is a finite number, else 1 / the dwell time
    valid from t = 0; None when the bound has neither (the continuous baseline, a case
    without certified rates)."""
    if bound is None or bound.max_spike_rate is None:
        rates = None
    else:
        try:
            rates = np.asarray(bound.max_spike_rate, dtype=float)
        except (TypeError, ValueError):
            rates = None
    dwell = certified_dwell_time(bound)
    if dwell is not None:
        from_dwell = 1.0 / dwell  # 0 for a neuron that cannot fire (dwell time inf)
        rates = from_dwell if rates is None or rates.shape != dwell.shape else \
            np.where(np.isfinite(rates) & (rates >= 0), rates, from_dwell)
    if rates is None or rates.size == 0 or not np.all(np.isfinite(rates) & (rates >= 0)):
        return None
    return rates


#: The largest estimated work (:class:`WorkEstimate`: integrator steps) a run may start
#: with, unless raised (``SimulationOptions.max_work``, ``--max-work``): hours of
#: simulation (a step of the bundled examples takes 5-35 us on one core).  Their
#: ``simulate`` runs estimate 1.3e5 (cart-pendulum) to 3.9e7 (the reference example's
#: variant with a spiking plant-input link); ``--horizon 1e12`` estimates 1e16 and more.
DEFAULT_MAX_WORK = 1e9


@dataclass(frozen=True)
class WorkEstimate:
    """The work of a run, estimated before it starts, summed over its trajectories.

    Attributes
    ----------
    steps
        Integrator steps: the horizon over the loop's largest step per trajectory (no
        accepted step is longer), plus one per spike (a jump ends a step).  Where the
        tolerances keep the steps shorter the true number is larger; where the loop
        spikes below its certified rates, smaller.  For the bundled examples'
        ``simulate`` runs the estimate is within a factor 2 of the steps counted.
    spikes
        Spikes at the certified rates (:func:`certified_rates`) over the horizon; 0 for a
        case without certified rates.
    trajectories
        Trajectories of the run.
    """

    steps: float = 0.0
    spikes: float = 0.0
    trajectories: int = 0

    def __add__(self, other: WorkEstimate) -> WorkEstimate:
        return WorkEstimate(self.steps + other.steps, self.spikes + other.spikes,
                            self.trajectories + other.trajectories)


def estimate_work(bound: BoundEntry | None, *, horizon: float, max_step: float, trajectories: int) -> WorkEstimate:
    """The work of ``trajectories`` runs of one case over [0, ``horizon``] with the
    largest step ``max_step`` (the assembled loop's: ``SimulationOptions.max_step`` or
    less, :class:`~spikecert.simulate._assemble.Assembled`), spiking at the certified
    rates of ``bound`` (none for ``None``)."""
    rates = certified_rates(bound)
    spikes = 0.0 if rates is None else float(np.sum(rates)) * horizon
    return WorkEstimate(steps=trajectories * (horizon / max_step + spikes), spikes=trajectories * spikes,
                        trajectories=int(trajectories))


def check_work(work: WorkEstimate, limit: float, run: str, *, shorten: str = "--horizon, --max-ics") -> None:
    """Refuse, before it starts, a run whose estimated steps exceed ``limit``.

    ``run`` says what the run is, for the message (e.g. "horizon 1e12 s x 40
    trajectories: ..."); ``shorten``, the options that make it shorter.

    Raises
    ------
    SpecError
        With the estimate and how to raise the limit.
    """
    if work.steps <= limit:
        return
    if work.spikes:
        spikes, how = f" and {short_number(work.spikes)} spikes", "a step per largest step of the loop and per " \
            "spike at the certified rates"
    else:
        spikes, how = "", "a step per largest step of the loop"
    raise SpecError(f"the run is too long to start: about {short_number(work.steps)} integrator steps{spikes} "
                    f"({run}; {how})", path="--max-work",
                    expected=f"at most {short_number(limit, 3)} steps: shorten the run ({shorten}) or raise the "
                             "limit (--max-work N; SimulationOptions.max_work in Python)")


def short_number(x: float, digits: int = 2) -> str:
    """``x`` to ``digits`` significant digits, an exponent without '+' or leading zeros
    (1.2e16, 1e9, 2e-5, 10, 0.5)."""
    return re.sub(r"e\+?(-?)0*(\d)", r"e\1\2", f"{x:.{digits}g}")
