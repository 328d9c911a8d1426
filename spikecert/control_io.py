"""python-control in and out.

In: :func:`loop_from_control` (``ClosedLoop.from_control``) builds a loop from
python-control systems, one per block (``StateSpace``, ``TransferFunction``, converted
and checked, or an interconnection ``LinearICSystem``), in continuous time, carrying
the state, input and output names into the loop.

Out: every linear block as a python-control ``StateSpace`` (:meth:`Plant.to_control`,
:meth:`Decoder.to_control`, :meth:`LTIController.to_control`,
:func:`controller_to_control`), and the closed loop about its target, with or without
the spike errors as inputs (:class:`LinearLoop`, from
:meth:`ClosedLoop.continuous_baseline` and :meth:`ClosedLoop.error_system`), so that
what was certified can be looked at with python-control's Bode, step and pole tools.

python-control's own conventions are kept: names are its ``states`` / ``inputs`` /
``outputs`` labels; a block it would call ``sys[3]`` has no name here.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ._matrix import as_matrix
from .errors import SpecError
from .model import (
    ActuatorLink,
    ClosedLoop,
    Decoder,
    Encoder,
    LTIController,
    Nonlinearity,
    ObserverController,
    Plant,
    Signal,
)
from .model.parts import _realize

if TYPE_CHECKING:  # pragma: no cover
    import control

__all__ = ["LinearLoop", "loop_from_control", "plant_to_control", "decoder_to_control", "controller_to_control",
           "linear_loop", "system_names"]

_ACCEPTED = "a control.StateSpace, TransferFunction or LinearICSystem in continuous time"


@dataclass(frozen=True)
class _System:
    """The matrices and names of one python-control block."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...] | None
    inputs: tuple[str, ...] | None
    outputs: tuple[str, ...] | None
    name: str | None


def _given(labels: object, default: str) -> tuple[str, ...] | None:
    """python-control's labels, or None when they are its defaults (``x[0]``, ``u[1]``...)."""
    names = tuple(str(v) for v in labels) if isinstance(labels, (list, tuple)) else ()
    if not names or all(re.fullmatch(rf"{default}\[\d+\]", v) for v in names):
        return None
    return names


def system_names(sys: object) -> dict[str, tuple[str, ...] | None]:
    """The ``states`` / ``inputs`` / ``outputs`` names a python-control system was given
    (None for each left at python-control's defaults ``x[i]``, ``u[i]``, ``y[i]``)."""
    return dict(states=_given(getattr(sys, "state_labels", None), "x"),
                inputs=_given(getattr(sys, "input_labels", None), "u"),
                outputs=_given(getattr(sys, "output_labels", None), "y"))


def _system(sys: object, where: str) -> _System:
    """A continuous-time python-control system's (A, B, C, D) and names.

    Raises
    ------
    SpecError
        For another type, a discrete-time system, a transfer function without an
        accurate realization.
    """
    import control

    if not isinstance(sys, (control.StateSpace, control.TransferFunction)):
        raise SpecError(f"is of type {type(sys).__module__.split('.')[0]}.{type(sys).__name__}", path=where,
                        expected=_ACCEPTED)
    dt = sys.dt
    if dt is not None and (dt is True or dt != 0):
        raise SpecError(f"is a discrete-time system (dt = {dt!r})", path=where,
                        expected="a continuous-time system (dt = 0, or None: unspecified); spikecert certifies "
                                 "continuous-time loops: give the continuous-time model the sampled one came from")
    ss = _realize(sys, where) if isinstance(sys, control.TransferFunction) else sys
    names = system_names(sys) if isinstance(sys, control.StateSpace) else \
        dict(system_names(sys), states=None)  # a realization's states are not the user's
    name = getattr(sys, "name", None)
    name = None if name is None or re.fullmatch(r"sys\[\d+\]", str(name)) else str(name)
    return _System(A=np.asarray(ss.A, dtype=float).reshape(ss.nstates, ss.nstates),
                   B=np.asarray(ss.B, dtype=float).reshape(ss.nstates, ss.ninputs),
                   C=np.asarray(ss.C, dtype=float).reshape(ss.noutputs, ss.nstates),
                   D=np.asarray(ss.D, dtype=float).reshape(ss.noutputs, ss.ninputs), name=name, **names)


def _plant(sys: object, F: ArrayLike | None, y0: ArrayLike | None,
           nonlinearity: Nonlinearity | None) -> tuple[Plant, str | None]:
    if isinstance(sys, Plant):
        return sys, None
    s = _system(sys, "plant")
    if np.any(s.D != 0):
        raise SpecError("has a nonzero feedthrough D", path="plant", expected="a strictly proper plant (D = 0)")
    return Plant(A=s.A, B=s.B, C=s.C, F=F, y0=y0, nonlinearity=nonlinearity, state_names=s.states,
                 input_names=s.inputs, output_names=s.outputs), s.name


def _filter(sys: object, where: str) -> Decoder | None:
    """A decoder / actuator filter x' = A x + B u_in, out = C x from a system with D = 0."""
    if sys is None or isinstance(sys, Decoder):
        return sys
    s = _system(sys, where)
    if np.any(s.D != 0):
        raise SpecError("has a nonzero feedthrough D", path=where,
                        expected="a strictly proper filter (D = 0): spikes are decoded by x' = A x + B s, out = C x")
    if s.A.shape[0] == 0:
        raise SpecError("has no state", path=where, expected="a filter with at least one state (THEORY section 1)")
    return Decoder(A=s.A, B=s.B, C=s.C, name=where)


def _controller(sys: object) -> LTIController | ObserverController:
    """An LTIController from a system, or a static gain from a matrix / number."""
    if isinstance(sys, (LTIController, ObserverController)):
        return sys
    if isinstance(sys, (int, float, np.ndarray, list, tuple)) and not isinstance(sys, bool):
        D = as_matrix(np.atleast_2d(np.asarray(sys, dtype=float)), name="controller")
        return LTIController(A=np.zeros((0, 0)), B=[], C=[], D=D)
    s = _system(sys, "controller")
    if s.A.shape[0] == 0:
        return LTIController(A=np.zeros((0, 0)), B=[], C=[], D=s.D)
    return LTIController(A=s.A, B=s.B, C=s.C, D=s.D)


def _encoder(thresholds: ArrayLike | None, amplitudes: ArrayLike | None, initial_potential: ArrayLike | None,
             n: int, where: str) -> Encoder | None:
    """The link's encoder: None (continuous) when ``thresholds`` is None; a number for every
    neuron, n numbers (one per channel, both neurons) or n x 2."""
    if thresholds is None:
        for key, given in (("amplitudes", amplitudes), ("initial_potential", initial_potential)):
            if given is not None:
                raise SpecError("is given for a continuous link", path=f"{where}.{key}",
                                expected=f"thresholds for the link too, or no {key}")
        return None

    def pairs(value: ArrayLike | None) -> ArrayLike | None:
        if value is None or np.ndim(value) == 0:
            return value
        arr = np.asarray(value, dtype=float)
        return np.column_stack([arr, arr]) if arr.ndim == 1 and arr.shape[0] == n else arr

    enc = Encoder(thresholds=pairs(thresholds), amplitudes=pairs(amplitudes),  # type: ignore[arg-type]
                  initial_potential=pairs(initial_potential), name=where)
    return enc.for_channels(n)


def _signal(value: object, n: int, where: str) -> Signal:
    if value is None:
        return Signal.zero(n)
    if isinstance(value, Signal):
        return value
    if isinstance(value, (str, int, float)):
        value = [value]
    return Signal.of(value, name=where)  # type: ignore[arg-type]


def loop_from_control(plant: object, decoder: object, controller: object, *, thresholds: ArrayLike | None,
                      amplitudes: ArrayLike | None = None, initial_potential: ArrayLike | None = None,
                      noise: object = None, disturbance: object = None, F: ArrayLike | None = None,
                      y0: ArrayLike | None = None, nonlinearity: Nonlinearity | None = None,
                      actuator: object = None, actuator_thresholds: ArrayLike | None = None,
                      name: str | None = None) -> ClosedLoop:
    """A :class:`ClosedLoop` from python-control systems (``ClosedLoop.from_control``).

    Parameters
    ----------
    plant
        x_p' = A x_p + B u, y = C x_p: a ``StateSpace`` / ``TransferFunction`` /
        ``LinearICSystem`` with D = 0 (or a :class:`Plant`).  Its state, input and output
        names (when not python-control's defaults) name x_p, u and y everywhere.
    decoder
        The sensor decoder x_f' = A_f x_f + B_f y_s, y_hat = C_f x_f (D = 0), or None: the
        controller reads y directly (then ``thresholds`` must be None: a continuous link).
    controller
        u = C x_c + D y_hat: a system (D allowed), a matrix or number (static gain), or a
        spikecert :class:`LTIController` / :class:`ObserverController`.
    thresholds
        The sensor link's thresholds: one number for every neuron, one per output
        channel (both neurons), or n_y x 2; None for a continuous sensor link.
    amplitudes, initial_potential
        The sensor neurons' spike amplitudes (default: the thresholds) and initial
        potentials (default 0), shaped like ``thresholds``.
    noise, disturbance
        None (none), a :class:`Signal`, or one expression of ``t`` per channel as in a
        spec file (``["0.01*sin(100*t)"]``; parsed safely, never evaluated as Python).
        Disturbances need ``F``.
    F, y0, nonlinearity
        The plant's disturbance input matrix, output offset and nonlinearity psi (see
        :class:`Plant`).
    actuator, actuator_thresholds
        The actuator filter x_g' = A_g x_g + B_g u_s, u = C_g x_g (a system with D = 0)
        and its link's thresholds (None: the filter is fed u_c continuously); or an
        :class:`ActuatorLink`.  Default: u = u_c.
    name
        The loop's name; default: the plant system's name, else ``"closed loop"``.

    Returns
    -------
    ClosedLoop

    Raises
    ------
    SpecError
        For a block of another type, a discrete-time block, a plant or filter with
        a feedthrough, shapes that do not connect, names that are not distinct, and
        thresholds that are not positive.

    Examples
    --------
    >>> import control
    >>> from spikecert import ClosedLoop
    >>> plant = control.ss([[0, 1], [2, -1]], [[0], [1]], [[1, 0]], 0, states=["angle", "rate"])
    >>> decoder = control.ss([[-50]], [[50]], [[1]], 0)
    >>> controller = control.ss([[-20]], [[1]], [[-10]], [[-30]])
    >>> loop = ClosedLoop.from_control(plant, decoder, controller, thresholds=0.01)
    >>> loop.encoder.thresholds.tolist()
    [[0.01, 0.01]]
    """
    plant_, plant_name = _plant(plant, F, y0, nonlinearity)
    enc = _encoder(thresholds, amplitudes, initial_potential, plant_.n_y, "encoder")
    if enc is not None and decoder is None:
        raise SpecError("is None but the sensor link spikes", path="decoder",
                        expected="the decoder filter that turns the spikes into y_hat (or thresholds=None)")
    if isinstance(actuator, ActuatorLink):
        if actuator_thresholds is not None:
            raise SpecError("is given with an ActuatorLink", path="actuator_thresholds",
                            expected="the thresholds inside the ActuatorLink's encoder")
        link = actuator
    elif actuator is None:
        if actuator_thresholds is not None:
            raise SpecError("is given without an actuator filter", path="actuator_thresholds",
                            expected="actuator=<the filter x_g' = A_g x_g + B_g u_s, u = C_g x_g>")
        link = None
    else:
        link = ActuatorLink(encoder=_encoder(actuator_thresholds, None, None, plant_.n_u, "links.actuator.encoder"),
                            decoder=_filter(actuator, "links.actuator.decoder"))
    return ClosedLoop(plant=plant_, encoder=enc, decoder=_filter(decoder, "decoder"),
                      controller=_controller(controller), noise=_signal(noise, plant_.n_y, "noise"),
                      disturbance=_signal(disturbance, plant_.n_d, "disturbance"),
                      name=name or plant_name or "closed loop", actuator=link)


def _ss(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, *, states: list[str], inputs: list[str],
        outputs: list[str], name: str | None = None) -> "control.StateSpace":
    import control

    kw: dict[str, Any] = dict(states=states, inputs=inputs, outputs=outputs)
    if name:
        kw["name"] = name
    return control.ss(A, B, C, D, **kw)


def plant_to_control(plant: Plant) -> "control.StateSpace":
    """:meth:`Plant.to_control`: x_p' = A x_p + B u (+ F d), y = C x_p, inputs (u, d)."""
    if plant.nonlinearity is not None:
        raise SpecError("has a nonlinearity psi", path="plant.nonlinearity",
                        expected="an LTI plant: a control.StateSpace cannot hold psi (export the linear part "
                                 "with Plant(A, B, C) if that is what you want)")
    names = plant.names()
    d = [f"d{i + 1}" for i in range(plant.n_d)]
    return _ss(plant.A, np.hstack([plant.B, plant.F]), plant.C, np.zeros((plant.n_y, plant.n_u + plant.n_d)),
               states=names["states"], inputs=names["inputs"] + d, outputs=names["outputs"])


def decoder_to_control(decoder: Decoder, prefix: str = "x_f") -> "control.StateSpace":
    """:meth:`Decoder.to_control`: x' = A x + B s, out = C x."""
    n, m, p = decoder.n_f, decoder.B.shape[1], decoder.C.shape[0]
    return _ss(decoder.A, decoder.B, decoder.C, np.zeros((p, m)), states=[f"{prefix}{i + 1}" for i in range(n)],
               inputs=[f"s{i + 1}" for i in range(m)], outputs=[f"out{i + 1}" for i in range(p)])


def controller_to_control(loop: ClosedLoop) -> "control.StateSpace":
    """The loop's controller in the generic form x_c' = A_c x_c + B_c y_hat,
    u_c = C_c x_c + D_c y_hat (an :class:`ObserverController` written out; its constant
    terms c_0, u_0 and a copied nonlinearity are not part of the LTI system)."""
    low = loop.lower()
    n_c, n_yhat = low.A_c.shape[0], low.D_c.shape[1]
    return _ss(low.A_c, low.B_c, low.C_c, low.D_c, states=[f"x_c{i + 1}" for i in range(n_c)],
               inputs=[f"y_hat{i + 1}" for i in range(n_yhat)], outputs=loop.plant.names()["inputs"])


@dataclass(frozen=True)
class LinearLoop:
    """The closed loop's linear part about its target X_eq (THEORY sections 2 and 7).

    x' = A x + B (e, w, d) in deviation coordinates x = X - X_eq, output x_p.  With
    ``spike_error``, e is every spiking link's spike error, stacked (sensor channels
    first), entering as X' = ... - B_e e (the input here is e itself); without it, the
    loop is the continuous baseline and the inputs are (w, d).  The plant's
    nonlinearity, when it has one, is not part of it (``nonlinear`` says so).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    x_eq: np.ndarray
    spike_error: bool
    nonlinear: bool
    name: str

    def to_control(self) -> "control.StateSpace":
        """The system as a python-control ``StateSpace`` with these names.

        Raises
        ------
        SpecError
            When the plant has a nonlinearity (the linear part alone is not the loop
            that was certified).
        """
        if self.nonlinear:
            raise SpecError("has a plant nonlinearity psi", path="plant.nonlinearity",
                            expected="an LTI loop: a control.StateSpace cannot hold psi")
        return _ss(self.A, self.B, self.C, self.D, states=list(self.states), inputs=list(self.inputs),
                   outputs=list(self.outputs), name=self.name)


def linear_loop(loop: ClosedLoop, *, spike_error: bool) -> LinearLoop:
    """:meth:`ClosedLoop.error_system` (``spike_error``) or :meth:`ClosedLoop.continuous_baseline`."""
    low = loop.lower()
    blocks = low.linear_blocks()
    names = loop.plant.names()
    dims = low.dims
    parts = [(f"x_{lk.role.symbol}", lk.n_x) for lk in low.state_order()] + [("x_c", dims["n_c"])]
    states = names["states"] + [f"{block}{i + 1}" for block, n in parts for i in range(n)]
    inputs = [f"w[{y}]" for y in names["outputs"]] + [f"d{i + 1}" for i in range(dims["n_d"])]
    columns = [blocks["B_w"], blocks["B_d"]]
    if spike_error:
        labels = []
        for link in low.spiking:  # named by the signal each encodes: y (plant outputs), u_c (its inputs)
            chans = names["outputs"] if link.role.source == "y" else names["inputs"]
            labels += [f"e[{c}]" for c in chans]
        inputs = labels + inputs
        columns = [-blocks["B_e"], *columns]
    B = np.hstack(columns)
    C = blocks["C_xp"]
    return LinearLoop(A=blocks["A"], B=B, C=C, D=np.zeros((C.shape[0], B.shape[1])), states=tuple(states),
                      inputs=tuple(inputs), outputs=tuple(names["states"]), x_eq=low.x_eq, spike_error=spike_error,
                      nonlinear=low.nonlinearity is not None, name=loop.name)
