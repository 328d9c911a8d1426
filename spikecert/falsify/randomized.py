"""Random certified LTI loops for soundness campaigns: falsify many loops and record the
worst attained / certified ratio of every claim (issue 10, part 3).

:func:`random_study` draws, from one integer seed, a loop in the class spikecert
certifies, from two families:

* (85%) 1-3 plant states, 1-2 encoded outputs, one first-order synaptic filter per
  channel, the observer-based controller of THEORY section 5 with random poles, and per
  channel either no noise, a known sinusoid or a noise known only by a bound (so both
  the exact and the worst-case signal routes are exercised), sometimes a disturbance
  known only by a bound, and in a third of the loops a sensor offset y_0 on every
  channel (the periodic-offset refinement of THEORY 4.2);
* (15%) a lightly damped oscillator under weak static output feedback with a slow small
  noise, where spikes are rare and the rate-limited refinement of THEORY 4.2 can win;
  its horizon is long enough for its slow transient to decay.

It is used by tests/falsify (a few loops) and by benchmarks/falsify_soundness.py
(thousands).
"""

from __future__ import annotations

import numpy as np

from ..design import design_observer_controller
from ..errors import DesignError
from ..expr import Expr, parse_expr
from ..linalg import spectral_abscissa
from ..model import ClosedLoop, Decoder, Encoder, LTIController, Plant, Signal, SimulationSettings, Study

__all__ = ["random_study"]

#: Redraws of the plant before giving up (the generator is deterministic per seed).
MAX_DRAWS = 2000
#: Closed-loop decay margin every drawn loop of the first family has at least (1/s).
MIN_MARGIN = 0.3
#: Share of the loops drawn from the resonant, weak-feedback family.
RESONANT_SHARE = 0.15
#: Share of the first family's loops with a sensor offset y_0.
OFFSET_SHARE = 0.35
#: The resonant family's horizon: this many time constants of its decay margin, at most
#: RESONANT_MAX_HORIZON seconds.
RESONANT_TIME_CONSTANTS = 30.0
RESONANT_MAX_HORIZON = 300.0


def _noise(rng: np.random.Generator, n_y: int) -> tuple[Signal, list[str]]:
    exprs: list[Expr | None] = []
    bounds: list[float | None] = []
    words: list[str] = []
    for _ in range(n_y):
        r = rng.random()
        expr: Expr | None = None
        bound: float | None = None
        if r < 0.3:
            words.append("0")
        elif r < 0.65:
            text = f"{rng.uniform(0.005, 0.05):.4f}*sin({rng.uniform(0.5, 15):.4f}*t + {rng.uniform(0, 6):.3f})"
            expr = parse_expr(text, names=("t",))
            words.append(text)
        else:
            bound = float(round(rng.uniform(0.002, 0.03), 4))
            words.append(f"|w| <= {bound:g}")
        exprs.append(expr)
        bounds.append(bound)
    return Signal(expressions=tuple(exprs), bounds=tuple(bounds)), words


def _resonant_study(seed: int, rng: np.random.Generator) -> tuple[Study, str]:
    """A lightly damped oscillator x'' + 2 zeta omega x' + omega^2 x = u under u = -k y_hat,
    with a slow sinusoidal noise of amplitude below the threshold's scale."""
    omega, zeta = float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.03, 0.1))
    k = float(rng.uniform(0.003, 0.05))
    a_f = -float(rng.uniform(2, 20))
    delta = float(np.exp(rng.uniform(np.log(3e-3), np.log(3e-2))))
    plant = Plant(A=[[0.0, 1.0], [-omega * omega, -2 * zeta * omega]], B=[[0.0], [1.0]], C=[[1.0, 0.0]])
    decoder = Decoder(A=[[a_f]], B=[[-a_f]], C=[[1.0]])
    ctrl = LTIController(A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)), D=[[-k]])
    amp, freq = float(rng.uniform(0.05, 0.3)) * delta, float(rng.uniform(0.1, 0.5)) * omega
    text = f"{amp:.3g}*sin({freq:.4f}*t)"
    noise = Signal(expressions=(parse_expr(text, names=("t",)),), bounds=(None,))
    loop = ClosedLoop(plant=plant, encoder=Encoder(thresholds=[[delta, delta]]), decoder=decoder, controller=ctrl,
                      noise=noise, disturbance=Signal.zero(0), name=f"random #{seed}")
    margin = -spectral_abscissa(loop.lower().linear_blocks()["A"])
    T = float(min(RESONANT_TIME_CONSTANTS / margin, RESONANT_MAX_HORIZON))
    ics = rng.uniform(-1, 1, size=(3, 2))
    sim = SimulationSettings(horizon=T, window=(0.9 * T, T), initial_conditions=ics, x_f0=np.zeros(1),
                             x_c0=np.zeros(0))
    desc = (f"random #{seed}: resonant omega={omega:.3g} zeta={zeta:.3g} k={k:.3g} Delta={delta:.3g} "
            f"noise=[{text}]")
    return Study.from_loop(loop, sim), desc


def random_study(seed: int) -> tuple[Study, str]:
    """A random certified-class LTI loop and its simulation settings, with a description."""
    rng = np.random.default_rng([20261217, seed])
    if rng.random() < RESONANT_SHARE:
        return _resonant_study(seed, rng)
    n_p = int(rng.integers(1, 4))
    n_y = int(rng.integers(1, min(n_p, 2) + 1))
    a_f = -rng.uniform(1, 20, size=n_y)
    b_f = np.where(rng.random(n_y) < 0.5, -a_f, rng.choice([-1, 1], size=n_y) * rng.uniform(0.5, 5, size=n_y))
    decoder = Decoder(A=np.diag(a_f), B=np.diag(b_f), C=np.eye(n_y))
    delta = float(np.exp(rng.uniform(np.log(1e-3), np.log(1e-1))))
    encoder = Encoder(thresholds=np.full((n_y, 2), delta),
                      initial_potential=(rng.random((n_y, 2)) < 0.5) * rng.uniform(0, 1, (n_y, 2)) * delta)
    noise, noise_words = _noise(rng, n_y)
    has_d = rng.random() < 0.4
    d_bound = float(round(rng.uniform(0.01, 0.2), 3)) if has_d else 0.0
    disturbance = Signal(expressions=(None,), bounds=(d_bound,)) if has_d else Signal.zero(0)
    y0 = rng.choice([-1, 1], size=n_y) * rng.uniform(0.2, 2.0, size=n_y) if rng.random() < OFFSET_SHARE else None
    for _ in range(MAX_DRAWS):
        plant = Plant(A=rng.normal(size=(n_p, n_p)), B=rng.normal(size=(n_p, 1)), C=rng.normal(size=(n_y, n_p)),
                      F=rng.normal(size=(n_p, 1)) if has_d else None, y0=y0)
        try:
            ctrl = design_observer_controller(plant, decoder, list(-rng.uniform(0.5, 4, size=n_p)),
                                              list(-rng.uniform(0.5, 8, size=n_p + n_y)))
        except DesignError:  # a nearly uncontrollable or unobservable draw
            continue
        if np.linalg.norm(ctrl.L) > 1e3 or np.linalg.norm(ctrl.K) > 1e2:
            continue  # badly conditioned designs: certified rates beyond the Zeno guard
        loop = ClosedLoop(plant=plant, encoder=encoder, decoder=decoder, controller=ctrl, noise=noise,
                          disturbance=disturbance, name=f"random #{seed}")
        if -spectral_abscissa(loop.lower().linear_blocks()["A"]) > MIN_MARGIN:
            break
    else:  # pragma: no cover - deterministic per seed; a generator bug
        raise RuntimeError(f"random loop #{seed}: no stable design drawn")
    n_c = loop.lower().dims["n_c"]
    ics = rng.uniform(-1, 1, size=(3, n_p))
    sim = SimulationSettings(horizon=6.0, window=(5.0, 6.0), initial_conditions=ics, x_f0=np.zeros(n_y),
                             x_c0=np.zeros(n_c))
    desc = (f"random #{seed}: n_p={n_p} n_y={n_y} Delta={delta:.3g} noise=[{'; '.join(noise_words)}]"
            + (f" |d| <= {d_bound:g}" if has_d else "")
            + ("" if y0 is None else f" y0=[{', '.join(f'{v:.3g}' for v in y0)}]"))
    return Study.from_loop(loop, sim), desc
