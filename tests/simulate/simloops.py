"""Loops of the simulator tests: the reference example built in Python (THEORY
section 6) and small open-loop encoder/decoder loops.  A module of its own (not
``conftest``) so that test modules can import it by a name no other test folder uses."""

from __future__ import annotations

import math

import numpy as np

from spikecert.design import design_observer_controller
from spikecert.expr import parse_expr
from spikecert.model import (
    ClosedLoop,
    Decoder,
    Encoder,
    LTIController,
    Nonlinearity,
    Plant,
    Signal,
)

A, B, C = 0.1, 1.0, 1.0
X1S = 3 * math.pi / 2
X3S = X1S + (A / B) * math.sin(X1S)
US = (A * C / B) * math.sin(X1S)
NOISE = (None, None, "0.2*sin(2*pi*20*t) + 0.5*cos(2*pi*500*t)", "0.1*sin(20*t + pi/4)")


def manipulator_loop(delta: float) -> ClosedLoop:
    """The flexible-joint manipulator with thresholds = amplitudes = delta."""
    plant = Plant(
        A=[[0, 1, 0, 0], [-B, 0, B, 0], [0, 0, 0, 1], [C, 0, -C, 0]],
        B=[[0], [0], [0], [1]],
        C=np.eye(4),
        y0=[X1S, 0, X3S, 0],
        nonlinearity=Nonlinearity(
            offset=np.array([0.0, -A * math.sin(X1S) - B * (X1S - X3S), 0.0, C * (X1S - X3S)]),
            G=[[0], [1], [0], [0]],
            H=[[1, 0, 0, 0]],
            phi=(parse_expr("-a*sin(z + x1s)").substitute({"a": A, "x1s": X1S}),),
            lipschitz=[A],
        ),
    )
    decoder = Decoder(A=-np.diag([1.0, 2, 3, 4]), B=-np.diag([1.0, 2, 3, 4]), C=np.eye(4))
    controller = design_observer_controller(plant, decoder, state_poles=[-1, -2, -3, -4],
                                            observer_poles=[-1, -2, -3, -4, -5, -6, -7, -8],
                                            u0=[US], copy_nonlinearity=True)
    noise = Signal(expressions=tuple(None if e is None else parse_expr(e) for e in NOISE),
                   bounds=(None,) * 4)
    return ClosedLoop(plant=plant, encoder=Encoder(thresholds=np.full((4, 2), delta)), decoder=decoder,
                      controller=controller, noise=noise, disturbance=Signal.zero(0),
                      name="single-link manipulator")


def manipulator_ics(num: int = 10) -> np.ndarray:
    """x_p(0) = (v1, 0, v3, 0), v1, v3 over k 2 pi / num, k = 0..num-1."""
    v = 2 * math.pi * np.arange(num) / num
    v1, v3 = np.meshgrid(v, v, indexing="ij")
    return np.column_stack([v1.ravel(), np.zeros(num * num), v3.ravel(), np.zeros(num * num)])


def open_loop(y0, noise=(None,), *, threshold=0.01, amplitudes=None, initial_potential=None,
              A_f=-1.0, B_f=1.0, C_f=None) -> ClosedLoop:
    """A loop whose encoder input is known: x_p' = 0, y = y0 + w(t) (n_y channels),
    decoder x_f' = A_f x_f + B_f y_s, no feedback."""
    y0 = np.atleast_1d(np.asarray(y0, float))
    n_y = y0.size
    A_f = np.atleast_2d(A_f)
    B_f = np.atleast_2d(B_f)
    n_f = A_f.shape[0]
    C_f = np.eye(n_f) if C_f is None else np.atleast_2d(C_f)
    plant = Plant(A=np.zeros((1, 1)), B=np.zeros((1, 1)), C=np.zeros((n_y, 1)), y0=y0)
    thr = np.broadcast_to(np.asarray(threshold, float), (n_y, 2))
    enc = Encoder(thresholds=thr, amplitudes=amplitudes, initial_potential=initial_potential)
    ctrl = LTIController(A=np.zeros((0, 0)), B=np.zeros((0, C_f.shape[0])), C=np.zeros((1, 0)),
                         D=np.zeros((1, C_f.shape[0])))
    signal = Signal(expressions=tuple(None if e is None else parse_expr(e) for e in noise),
                    bounds=(None,) * n_y)
    return ClosedLoop(plant=plant, encoder=enc, decoder=Decoder(A=A_f, B=B_f, C=C_f), controller=ctrl,
                      noise=signal, disturbance=Signal.zero(0), name="open loop")

