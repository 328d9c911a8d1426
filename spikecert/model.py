"""The closed loop as data: plant, spike encoder, decoder, controller, signals.

All objects are immutable.  They can be built from a spec file
(:func:`spikecert.spec.load_spec`) or directly from Python; an LTI plant may be
given as a :class:`control.StateSpace` via :meth:`Plant.from_statespace`.

The one place where the parts are put together is :meth:`ClosedLoop.lower`,
which returns the numeric form (:class:`LoweredLoop`) that both ``certify`` and
``simulate`` work from (THEORY section 1):

    x_p' = A_p x_p + B_p u + F_p d + psi(x_p)        y = C_p x_p + y_0 + w
    x_f' = A_f x_f + B_f y_s                          y_hat = C_f x_f
    x_c' = A_c x_c + B_c y_hat + c_0 + G_c (phi(H_c x_c) - phi(0))
    u    = C_c x_c + D_c y_hat + u_0

with psi(x) = psi_0 + G (phi(H x) - phi(0)), phi acting componentwise.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, TypedDict, Unpack

import numpy as np
from numpy.typing import ArrayLike

from ._matrix import as_float_array, as_matrix, as_vector, frozen
from .cases import Case, Threshold
from .errors import SpecError
from .expr import Expr
from .linalg import series_pair

if TYPE_CHECKING:  # pragma: no cover
    import control

    from .control_io import LinearLoop

__all__ = [
    "Nonlinearity",
    "Plant",
    "Encoder",
    "Decoder",
    "LTIController",
    "ObserverController",
    "Signal",
    "ActuatorLink",
    "ClosedLoop",
    "SpikingLink",
    "LoweredLoop",
    "SimulationSettings",
    "Study",
    "loop_fingerprint",
    "window_for",
]


@dataclass(frozen=True)
class Nonlinearity:
    """psi(x) = psi_0 + G (phi(H x) - phi(0)), phi_j a scalar function of z_j = (H x)_j.

    Parameters
    ----------
    offset
        psi_0 = psi(0), length n_p.
    G, H
        Structure matrices, n_p x m and m x n_p.
    phi
        m expressions of the scalar variable ``z``.
    lipschitz
        Declared Lipschitz constant L_j of each phi_j (verified by ``certify``).
    region
        Optional (lo, hi) per component where the declared bound is claimed when it
        does not hold on the whole real line; ``None`` = the whole line.
    """

    offset: np.ndarray
    G: np.ndarray
    H: np.ndarray
    phi: tuple["Expr", ...]
    lipschitz: np.ndarray
    region: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        # Like every other part, the arrays may be given as any array-like.
        offset = as_vector(self.offset, name="plant.nonlinearity.offset")
        n = offset.shape[0]
        m = len(self.phi)
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "G", as_matrix(self.G, shape=(n, m), name="plant.nonlinearity.G"))
        object.__setattr__(self, "H", as_matrix(self.H, shape=(m, n), name="plant.nonlinearity.H"))
        object.__setattr__(self, "lipschitz", as_vector(self.lipschitz, size=m, name="plant.nonlinearity.lipschitz"))
        if np.any(self.lipschitz < 0):
            raise SpecError("has a negative entry", path="plant.nonlinearity.lipschitz",
                            expected="Lipschitz constants >= 0")
        for j, expr in enumerate(self.phi):
            _check_expr(expr, {"z"}, f"plant.nonlinearity.phi[{j}]", "an expression of the scalar z only")

    @property
    def m(self) -> int:
        return len(self.phi)

    def phi_values(self, z: np.ndarray) -> np.ndarray:
        """phi(z) componentwise."""
        return np.array([e.evaluate({"z": float(zj)}) for e, zj in zip(self.phi, z)])

    def phi0(self) -> np.ndarray:
        return self.phi_values(np.zeros(self.m))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.offset + self.G @ (self.phi_values(self.H @ x) - self.phi0())


class _PlantOptions(TypedDict, total=False):
    """The keyword arguments of :class:`Plant` besides A, B, C."""

    F: ArrayLike | None
    y0: ArrayLike | None
    nonlinearity: Nonlinearity | None
    state_names: tuple[str, ...] | None
    input_names: tuple[str, ...] | None
    output_names: tuple[str, ...] | None


@dataclass(frozen=True, init=False)
class Plant:
    """x_p' = A x_p + B u + F d + psi(x_p),  y = C x_p + y0 + w.

    The matrices may be given as any array-like; they are stored as read-only float
    arrays.  ``F`` defaults to no disturbance input (n_p x 0), ``y0`` to zero.
    ``state_names``, ``input_names`` and ``output_names`` (one string each, or None)
    name x_p, u and y in certificates, tables and reports.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    F: np.ndarray
    y0: np.ndarray
    nonlinearity: Nonlinearity | None
    state_names: tuple[str, ...] | None
    input_names: tuple[str, ...] | None
    output_names: tuple[str, ...] | None

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike, F: ArrayLike | None = None,
                 y0: ArrayLike | None = None, nonlinearity: Nonlinearity | None = None,
                 state_names: tuple[str, ...] | None = None, input_names: tuple[str, ...] | None = None,
                 output_names: tuple[str, ...] | None = None) -> None:
        A_ = as_matrix(A, square=True, name="plant.A")
        n = A_.shape[0]
        B_ = as_matrix(B, shape=(n, None), name="plant.B")
        C_ = as_matrix(C, shape=(None, n), name="plant.C")
        F_ = np.zeros((n, 0)) if F is None else F
        F_ = as_matrix(F_, shape=(n, None), name="plant.F") if np.size(F_) else frozen(np.zeros((n, 0)))
        y0_ = np.zeros(C_.shape[0]) if y0 is None else y0
        y0_ = as_vector(y0_, size=C_.shape[0], name="plant.y0")
        names = dict(state_names=_names(state_names, n, "plant.states"),
                     input_names=_names(input_names, B_.shape[1], "plant.inputs"),
                     output_names=_names(output_names, C_.shape[0], "plant.outputs"))
        for key, val in dict(A=A_, B=B_, C=C_, F=F_, y0=y0_, nonlinearity=nonlinearity, **names).items():
            object.__setattr__(self, key, val)
        if nonlinearity is not None and nonlinearity.offset.shape[0] != n:
            raise SpecError(f"has length {nonlinearity.offset.shape[0]}",
                            path="plant.nonlinearity.offset", expected=f"length n_p = {n}")

    @classmethod
    def from_statespace(cls, sys: object, **kwargs: Unpack[_PlantOptions]) -> "Plant":
        """Build an LTI plant from a continuous-time python-control system.

        Parameters
        ----------
        sys
            A :class:`control.StateSpace`, or a :class:`control.TransferFunction`
            (realized with :func:`control.tf2ss`; the realization is checked to give the
            same transfer function).  Continuous time: ``dt = 0`` or ``None``
            (python-control's "unspecified").  The plant must be strictly proper (D = 0).
        **kwargs
            Passed on to :class:`Plant` (``F``, ``y0``, ``nonlinearity``, ``state_names``,
            ``input_names``, ``output_names``; the names default to the system's labels
            when they are not python-control's ``x[i]``, ``u[i]``, ``y[i]``).

        Raises
        ------
        SpecError
            For a discrete-time system (``dt > 0`` or ``True``), a non-proper transfer
            function, a nonzero feedthrough, or any other type of object.
        """
        import control

        accepted = "a control.StateSpace or control.TransferFunction in continuous time"
        if not isinstance(sys, (control.StateSpace, control.TransferFunction)):
            raise SpecError(f"is a {type(sys).__name__}", path="plant", expected=accepted)
        dt = sys.dt
        if dt is not None and (dt is True or dt != 0):
            raise SpecError(f"is a discrete-time system (dt = {dt!r})", path="plant",
                            expected="a continuous-time system (dt = 0, or None: unspecified); "
                                     "spikecert certifies continuous-time loops: give the "
                                     "continuous-time model the sampled one was derived from")
        ss = _realize(sys) if isinstance(sys, control.TransferFunction) else sys
        D = np.asarray(ss.D)
        if np.any(D != 0):
            raise SpecError("has a nonzero feedthrough D", path="plant",
                            expected="a strictly proper plant (D = 0)")
        from .control_io import system_names

        given = system_names(sys)
        if isinstance(sys, control.TransferFunction):
            given["states"] = None  # a realization's states are not the user's
        for key, names in (("state_names", given["states"]), ("input_names", given["inputs"]),
                           ("output_names", given["outputs"])):
            kwargs.setdefault(key, names)  # type: ignore[misc]
        return cls(A=np.asarray(ss.A), B=np.asarray(ss.B), C=np.asarray(ss.C), **kwargs)

    @property
    def n_p(self) -> int:
        return self.A.shape[0]

    @property
    def n_u(self) -> int:
        return self.B.shape[1]

    @property
    def n_y(self) -> int:
        return self.C.shape[0]

    @property
    def n_d(self) -> int:
        return self.F.shape[1]

    def psi0(self) -> np.ndarray:
        return np.zeros(self.n_p) if self.nonlinearity is None else self.nonlinearity.offset.copy()

    def names(self) -> dict[str, list[str]]:
        """The names of x_p, u and y (``x1``, ``u1``, ``y1``, ... where none were given)."""
        return dict(states=list(self.state_names or (f"x{i + 1}" for i in range(self.n_p))),
                    inputs=list(self.input_names or (f"u{i + 1}" for i in range(self.n_u))),
                    outputs=list(self.output_names or (f"y{i + 1}" for i in range(self.n_y))))

    @property
    def named(self) -> bool:
        """Whether any of x_p, u, y was given names."""
        return any(v is not None for v in (self.state_names, self.input_names, self.output_names))

    def to_control(self) -> "control.StateSpace":
        """The plant as a python-control system (x_p' = A x_p + B u, y = C x_p), named.

        Raises
        ------
        SpecError
            When the plant has a nonlinearity psi (a StateSpace cannot hold it).
        """
        from .control_io import plant_to_control

        return plant_to_control(self)


def _names(value: object, n: int, path: str) -> tuple[str, ...] | None:
    """``value`` as a tuple of ``n`` distinct non-empty names, or None."""
    if value is None:
        return None
    if isinstance(value, str) or not isinstance(value, (tuple, list)) or \
            not all(isinstance(v, str) and v.strip() for v in value):
        raise SpecError(_type_found(value) if not isinstance(value, (tuple, list)) else "is not a list of names",
                        path=path, found=value, expected=f"a list of {n} non-empty names")
    if len(value) != n:
        raise SpecError(f"has {len(value)} names", path=path, expected=f"{n} names")
    if len(set(value)) != n:
        raise SpecError("has a name twice", path=path, found=list(value), expected=f"{n} distinct names")
    return tuple(value)


#: A realization of a transfer function must reproduce it at test points off the
#: imaginary axis to this relative accuracy (and absolute REALIZATION_ATOL times its size).
REALIZATION_RTOL = 1e-8
REALIZATION_ATOL = 1e-12


def _realize(tf: control.TransferFunction, path: str = "plant") -> control.StateSpace:
    """A state-space realization of ``tf`` (control.tf2ss), checked against ``tf``."""
    import control

    for i in range(tf.noutputs):
        for j in range(tf.ninputs):
            num = np.trim_zeros(np.atleast_1d(np.asarray(tf.num[i][j], dtype=float)), "f")
            den = np.trim_zeros(np.atleast_1d(np.asarray(tf.den[i][j], dtype=float)), "f")
            if num.size > den.size:
                raise SpecError(f"is a non-proper transfer function (entry [{i}][{j}]: numerator "
                                f"degree {num.size - 1} > denominator degree {den.size - 1})",
                                path=path, expected="a strictly proper transfer function")
    try:
        ss = control.tf2ss(tf)
    except control.ControlMIMONotImplemented:
        raise SpecError(f"is a {tf.noutputs}x{tf.ninputs} transfer function, which python-control "
                        "converts only with slycot", path=path,
                        expected="a control.StateSpace (or install slycot)") from None
    # The realization must reproduce the transfer function (at points off the imaginary axis).
    for s in (0.31 + 1.13j, -0.57 + 2.29j, 1.7 - 0.4j):
        want = np.asarray(tf(s, squeeze=False), dtype=complex).reshape(tf.noutputs, tf.ninputs)
        n = ss.A.shape[0]
        got = ss.C @ np.linalg.solve(s * np.eye(n) - ss.A, ss.B) + ss.D
        if not np.allclose(got, want, rtol=REALIZATION_RTOL, atol=REALIZATION_ATOL * (1 + np.abs(want).max())):
            raise SpecError("has no accurate state-space realization (control.tf2ss reproduces it "
                            f"only to {np.abs(got - want).max():.3g} at s = {s})", path=path,
                            expected="a control.StateSpace of the plant")
    return ss


def absorbed_gain(ratios: np.ndarray) -> np.ndarray:
    """kappa_i, the gain of channel i's encoder that the decoder absorbs (B_f diag(kappa),
    THEORY section 1): the mean of the channel's two amplitude/threshold ratios, exact when
    they are equal (check amplitude_threshold).  The one place kappa is computed."""
    return np.asarray(ratios, dtype=float).mean(axis=1)


@dataclass(frozen=True, init=False)
class Encoder:
    """Two integrate-and-fire neurons per output channel (THEORY section 1).

    Arrays are n_y x 2: column 0 is the positive neuron (i,1), column 1 the
    negative neuron (i,2).  ``initial_potential`` is in absolute units, in [0, Delta].
    The amplitudes default to the thresholds, the initial potentials to zero.

    A single number for ``thresholds`` (``Encoder(thresholds=0.01)``) means every neuron
    of the link: the encoder is ``broadcast`` and :class:`ClosedLoop` gives it one pair of
    neurons per channel of its link (amplitudes and initial potentials, when given, must
    then be numbers too).
    """

    thresholds: np.ndarray
    amplitudes: np.ndarray
    initial_potential: np.ndarray
    broadcast: bool

    def __init__(self, thresholds: ArrayLike, amplitudes: ArrayLike | None = None,
                 initial_potential: ArrayLike | None = None, *, name: str = "encoder") -> None:
        pairs = "n_y x 2 numbers (positive, negative neuron per channel)"
        scalar = np.ndim(thresholds) == 0
        if scalar:
            for key, given in (("amplitudes", amplitudes), ("initial_potential", initial_potential)):
                if given is not None and np.ndim(given) != 0:
                    raise SpecError(f"has shape {np.shape(given)}", path=f"{name}.{key}",
                                    expected="one number, like the thresholds (or n_y x 2 arrays for both)")
        th = np.atleast_2d(as_float_array(thresholds, name=f"{name}.thresholds", expected=pairs))
        if scalar:
            th = np.full((1, 2), float(th.flat[0]))
        if th.ndim != 2 or th.shape[1] != 2:
            raise SpecError(f"has shape {th.shape}", path=f"{name}.thresholds",
                            expected="n_y x 2 (positive, negative neuron per channel)")
        if not np.all(np.isfinite(th)):
            raise SpecError("has a threshold that is not finite", path=f"{name}.thresholds",
                            found=th.tolist(), expected="positive thresholds")
        if np.any(th <= 0):
            raise SpecError("has a threshold <= 0", path=f"{name}.thresholds",
                            expected="positive thresholds")
        amp = th if amplitudes is None else as_float_array(amplitudes, name=f"{name}.amplitudes", expected=pairs)
        if scalar and amplitudes is not None:
            amp = np.full((1, 2), float(amp.flat[0]))
        if amp.shape != th.shape or np.any(~np.isfinite(amp)) or np.any(amp <= 0):
            raise SpecError("must be positive with the shape of the thresholds",
                            path=f"{name}.amplitudes", found=amp.tolist())
        xi0 = np.zeros_like(th) if initial_potential is None else \
            as_float_array(initial_potential, name=f"{name}.initial_potential", expected=pairs)
        if scalar and initial_potential is not None:
            xi0 = np.full((1, 2), float(xi0.flat[0]))
        if xi0.shape != th.shape:
            raise SpecError(f"has shape {xi0.shape}", path=f"{name}.initial_potential",
                            expected=f"shape {th.shape}")
        if not np.all(np.isfinite(xi0)):  # NaN passes both comparisons below
            raise SpecError("has a potential that is not finite", path=f"{name}.initial_potential",
                            found=xi0.tolist(), expected="0 <= xi(0) <= Delta")
        if np.any(xi0 < 0) or np.any(xi0 > th):
            raise SpecError("is outside [0, threshold]", path=f"{name}.initial_potential",
                            found=xi0.tolist(), expected="0 <= xi(0) <= Delta")
        object.__setattr__(self, "thresholds", frozen(th))
        object.__setattr__(self, "amplitudes", frozen(amp))
        object.__setattr__(self, "initial_potential", frozen(xi0))
        object.__setattr__(self, "broadcast", scalar)

    def for_channels(self, n: int) -> "Encoder":
        """A broadcast encoder with one pair of neurons per channel of ``n`` (itself when it
        is not broadcast)."""
        if not self.broadcast:
            return self
        rows = (n, 2)
        return Encoder(thresholds=np.broadcast_to(self.thresholds, rows),
                       amplitudes=np.broadcast_to(self.amplitudes, rows),
                       initial_potential=np.broadcast_to(self.initial_potential, rows))

    @property
    def n_y(self) -> int:
        return self.thresholds.shape[0]

    @property
    def ratios(self) -> np.ndarray:
        """alpha / Delta per neuron."""
        return self.amplitudes / self.thresholds

    @property
    def gain(self) -> np.ndarray:
        """kappa per channel: the gain the decoder absorbs (:func:`absorbed_gain`)."""
        return absorbed_gain(self.ratios)

    def error_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The box [lo, hi] that E_i(t) = int_0^t (y_i - y_s,i) lives in, for all t >= 0.

        E_i(t) = (xi_i1(t) - xi_i1(0)) - (xi_i2(t) - xi_i2(0)) with xi in [0, Delta]
        (THEORY section 2), in threshold units (amplitude = threshold).
        """
        xi0 = self.initial_potential
        d1, d2 = self.thresholds[:, 0], self.thresholds[:, 1]
        lo = -xi0[:, 0] - (d2 - xi0[:, 1])
        hi = (d1 - xi0[:, 0]) + xi0[:, 1]
        return lo, hi


@dataclass(frozen=True, init=False)
class Decoder:
    """x_f' = A_f x_f + B_f y_s,  y_hat = C_f x_f (matrices given as any array-like)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike, *, name: str = "decoder") -> None:
        A_ = as_matrix(A, square=True, name=f"{name}.A")
        object.__setattr__(self, "A", A_)
        object.__setattr__(self, "B", as_matrix(B, shape=(A_.shape[0], None), name=f"{name}.B"))
        object.__setattr__(self, "C", as_matrix(C, shape=(None, A_.shape[0]), name=f"{name}.C"))

    @property
    def n_f(self) -> int:
        return self.A.shape[0]

    def to_control(self) -> "control.StateSpace":
        """The filter as a python-control system x' = A x + B s, out = C x."""
        from .control_io import decoder_to_control

        return decoder_to_control(self)


@dataclass(frozen=True, init=False)
class LTIController:
    """x_c' = A x_c + B y_hat,  u = C x_c + D y_hat + u0 (``u0`` defaults to zero).

    A static controller (u = D y_hat + u0) has an empty ``A``; its ``B`` and ``C`` must
    then be empty too (``[]``, or arrays with a zero dimension).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    u0: np.ndarray

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike, u0: ArrayLike | None = None) -> None:
        A_ = as_matrix(A, name="controller.A")
        A_ = as_matrix(A_, square=True, name="controller.A") if A_.size else frozen(np.zeros((0, 0)))
        n = A_.shape[0]
        D_ = as_matrix(D, name="controller.D")
        if n:
            B_ = as_matrix(B, shape=(n, D_.shape[1]), name="controller.B")
            C_ = as_matrix(C, shape=(D_.shape[0], n), name="controller.C")
        else:  # static: B and C have no state to act on or read, so they must be empty
            for key, given in (("B", B), ("C", C)):
                M = as_matrix(given, name=f"controller.{key}")
                if M.size:
                    raise SpecError(f"is {M.shape[0]}x{M.shape[1]} but controller.A is empty (a static controller "
                                    "u = D y_hat + u0)", path=f"controller.{key}",
                                    expected=f"an empty {key} ([]), or a nonempty A for a dynamic controller")
            B_ = frozen(np.zeros((0, D_.shape[1])))
            C_ = frozen(np.zeros((D_.shape[0], 0)))
        u0_ = np.zeros(D_.shape[0]) if u0 is None else u0
        for key, val in dict(A=A_, B=B_, C=C_, D=D_, u0=as_vector(u0_, size=D_.shape[0], name="controller.u0")).items():
            object.__setattr__(self, key, val)

    def to_control(self) -> "control.StateSpace":
        """The controller as a python-control system x_c' = A x_c + B y_hat,
        u = C x_c + D y_hat (the constant u0 is not part of it)."""
        import control

        return control.ss(self.A, self.B, self.C, self.D)


@dataclass(frozen=True, init=False)
class ObserverController:
    """The observer-based controller of THEORY section 5/6 on the augmented model.

    x_c' = A_cont x_c + B_cont u + Psi(x_c) + L (y_hat - C_cont x_c),  u = K x_c + u0,
    Psi(x_c) = (psi(x_c[:n_p]) if ``copy_nonlinearity`` else psi(0), B_f y0).

    ``K`` is n_u x (n_p + n_f); ``L`` is (n_p + n_f) x n_yhat.  ``design`` records how
    they were obtained (pole lists, algorithm, achieved poles), for the report (default
    empty).
    """

    K: np.ndarray
    L: np.ndarray
    u0: np.ndarray
    copy_nonlinearity: bool
    design: dict

    def __init__(self, K: ArrayLike, L: ArrayLike, u0: ArrayLike | None = None, copy_nonlinearity: bool = True,
                 design: dict | None = None) -> None:
        K_ = as_matrix(K, name="controller.K")
        L_ = as_matrix(L, shape=(K_.shape[1], None), name="controller.L")
        u0_ = np.zeros(K_.shape[0]) if u0 is None else u0
        object.__setattr__(self, "K", K_)
        object.__setattr__(self, "L", L_)
        object.__setattr__(self, "u0", as_vector(u0_, size=K_.shape[0], name="controller.u0"))
        object.__setattr__(self, "copy_nonlinearity", copy_nonlinearity)
        object.__setattr__(self, "design", {} if design is None else design)


@dataclass(frozen=True)
class Signal:
    """A known signal per channel (expression of t, or None = zero) and/or a
    declared bound on sup|s_i| (None = derive it from the expression).

    ``expressions`` and ``bounds`` have one entry per channel.  An expression is a
    parsed :class:`~spikecert.expr.Expr` of ``t`` only (:func:`spikecert.expr.parse_expr`);
    a bound is a finite number >= 0.  Both are stored as tuples, the bounds as floats.

    Raises
    ------
    SpecError
        For lengths that differ, an expression that is not parsed or uses another name
        than ``t``, and a bound that is not a finite number >= 0 (a negative bound on
        sup|s_i| would be taken for a tighter bound than any true one).
    """

    expressions: tuple["Expr | None", ...]
    bounds: tuple[float | None, ...]

    def __post_init__(self) -> None:
        exprs = _channel_tuple(self.expressions, "signal.expressions")
        bounds = _channel_tuple(self.bounds, "signal.bounds")
        if len(bounds) != len(exprs):
            raise SpecError(f"has {len(bounds)} entries", path="signal.bounds",
                            expected=f"one per channel of signal.expressions ({len(exprs)}): a bound or None")
        for i, expr in enumerate(exprs):
            if expr is not None:
                _check_expr(expr, {"t"}, f"signal.expressions[{i}]", "an expression of t, or None for a zero channel")
        object.__setattr__(self, "expressions", exprs)
        object.__setattr__(self, "bounds", tuple(_declared_bound(b, f"signal.bounds[{i}]")
                                                 for i, b in enumerate(bounds)))

    @classmethod
    def zero(cls, n: int) -> "Signal":
        return cls(expressions=(None,) * n, bounds=(0.0,) * n)

    @classmethod
    def of(cls, signals: "Sequence[str | float | Expr | None]", bounds: "Sequence[float | None] | None" = None,
           *, name: str = "signal") -> "Signal":
        """A signal from one expression of ``t`` per channel, as a spec file writes it
        (``Signal.of(["0.01*sin(100*t)"])``), parsed by the safe expression parser (never
        evaluated as Python); a number is a constant channel, None a zero one.  ``bounds``
        (one per channel, None = derive from the expression) as in the spec's ``bounds``.
        """
        from .expr import parse_expr

        items = _channel_tuple(signals, f"{name}.signals")
        exprs: list[Expr | None] = []
        for i, item in enumerate(items):
            if item is None or isinstance(item, Expr):
                exprs.append(item)
                continue
            e = parse_expr(item, names=("t",), path=f"{name}.signals[{i}]")
            exprs.append(None if e.is_constant() and e.value() == 0.0 else e)
        given = (None,) * len(exprs) if bounds is None else _channel_tuple(bounds, f"{name}.bounds")
        return cls(expressions=tuple(exprs),
                   bounds=tuple(0.0 if e is None and b is None else b for e, b in zip(exprs, given))
                   if len(given) == len(exprs) else given)

    @property
    def n(self) -> int:
        return len(self.expressions)

    def is_zero(self) -> bool:
        return all(e is None for e in self.expressions) and all(b == 0.0 for b in self.bounds)

    def values(self, t: float) -> np.ndarray:
        return np.array([0.0 if e is None else e.evaluate({"t": float(t)}) for e in self.expressions])


_BOUND = "a finite bound >= 0 on sup|s(t)|, or None to derive it from the expression"


def _channel_tuple(value: object, path: str) -> tuple:
    """One entry per channel: a tuple or list (not a string), returned as a tuple."""
    if isinstance(value, (tuple, list)):
        return tuple(value)
    raise SpecError(_type_found(value), path=path, expected="a tuple with one entry per channel")


def _check_expr(expr: object, names: set[str], path: str, expected: str) -> None:
    """``expr`` must be a parsed expression using no other variable than ``names``."""
    if not isinstance(expr, Expr):
        raise SpecError(_type_found(expr), path=path, found=expr,
                        expected=f"a parsed expression (spikecert.expr.parse_expr): {expected}")
    extra = expr.free_names() - names
    if extra:
        raise SpecError(f"uses {sorted(extra)}", path=path, expected=expected)


def _declared_bound(value: object, path: str) -> float | None:
    """A declared bound on sup|s|: None, or a finite float >= 0."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SpecError(_type_found(value), path=path, found=value, expected=_BOUND)
    bound = float(value)
    if not math.isfinite(bound):
        raise SpecError("is not finite", path=path, found=value, expected=_BOUND)
    if bound < 0:
        raise SpecError("is negative", path=path, found=value, expected=_BOUND)
    return bound


#: The default of ``ClosedLoop.noise`` / ``disturbance``: no signal (replaced by
#: ``Signal.zero(n)`` of the right size when the loop is built).
NO_SIGNAL = Signal(expressions=(), bounds=())


@dataclass(frozen=True)
class ActuatorLink:
    """The controller-to-actuator link (THEORY section 7).

    ``encoder`` turns the controller output u_c into spikes (2 n_u neurons); ``None``
    feeds u_c continuously.  ``decoder`` is the actuator filter
    x_g' = A_g x_g + B_g u_s, u = C_g x_g (``None``: u = u_c, only for a continuous
    link: spikes need a filter to decode them).
    """

    encoder: Encoder | None = None
    decoder: Decoder | None = None

    def __post_init__(self) -> None:
        if self.encoder is not None and not isinstance(self.encoder, Encoder):
            raise SpecError(_type_found(self.encoder), path="links.actuator.encoder",
                            expected="a spikecert.model.Encoder, or None for a continuous link")
        if self.decoder is not None and not isinstance(self.decoder, Decoder):
            raise SpecError(_type_found(self.decoder), path="links.actuator.decoder",
                            expected="a spikecert.model.Decoder (A_g, B_g, C_g), or None for a direct feed")
        if self.encoder is not None and self.decoder is None:
            raise SpecError("is spiking but has no decoder", path="links.actuator.decoder",
                            expected="the actuator filter (A_g, B_g, C_g) that decodes the spikes")

    @property
    def spiking(self) -> bool:
        return self.encoder is not None


#: The names of the links, in the order their neurons are stacked (THEORY section 7).
LINKS = ("sensor", "actuator")


def stacked_encoder(encoders: "tuple[Encoder, ...]") -> Encoder:
    """One encoder whose rows are the rows of ``encoders`` in order (the neurons of every
    spiking link: sensor channels first, then actuator channels)."""
    if len(encoders) == 1:
        return encoders[0]
    return Encoder(thresholds=np.vstack([e.thresholds for e in encoders]),
                   amplitudes=np.vstack([e.amplitudes for e in encoders]),
                   initial_potential=np.vstack([e.initial_potential for e in encoders]))


@dataclass(frozen=True)
class ClosedLoop:
    """Plant, links, controller and the exogenous signals.

    The sensor link is ``encoder`` (None: y reaches the decoder or the controller
    continuously) and ``decoder`` (None: the controller reads y directly; only for a
    continuous sensor link).  The actuator link is ``actuator`` (None: u = u_c).  At
    least one link spikes.  Neurons are stacked sensor first, then actuator
    (:attr:`spike_encoder`); a case's thresholds are the stacked ones.
    """

    plant: Plant
    encoder: Encoder | None
    decoder: Decoder | None
    controller: LTIController | ObserverController
    noise: Signal = NO_SIGNAL
    disturbance: Signal = NO_SIGNAL
    name: str = "closed loop"
    actuator: ActuatorLink | None = None

    def __post_init__(self) -> None:
        self._fill_defaults()
        self._check_part_types()
        p, f, a = self.plant, self.decoder, self.actuator
        if self.encoder is None and (a is None or not a.spiking):
            raise SpecError("has no spiking link", path="links",
                            expected="a spiking sensor link (encoder + decoder), a spiking actuator link, or both: "
                                     "spikecert certifies loops with spikes in them")
        if self.encoder is not None:
            if f is None:
                raise SpecError("is spiking but has no decoder", path="decoder",
                                expected="the sensor decoder filter (A_f, B_f, C_f) that decodes the spikes")
            if self.encoder.n_y != p.n_y:
                raise SpecError(f"describes {self.encoder.n_y} channels", path="encoder",
                                expected=f"one pair of neurons per plant output (n_y = {p.n_y})")
        if f is not None and f.B.shape[1] != p.n_y:
            raise SpecError(f"has {f.B.shape[1]} columns", path="decoder.B",
                            expected=f"n_y = {p.n_y} columns (one per encoded channel)")
        if a is not None:
            if a.encoder is not None and a.encoder.n_y != p.n_u:
                raise SpecError(f"describes {a.encoder.n_y} channels", path="links.actuator.encoder",
                                expected=f"one pair of neurons per controller output (n_u = {p.n_u})")
            g = a.decoder
            if g is not None and g.B.shape[1] != p.n_u:
                raise SpecError(f"has {g.B.shape[1]} columns", path="links.actuator.decoder.B",
                                expected=f"n_u = {p.n_u} columns (one per controller output)")
            if g is not None and g.C.shape[0] != p.n_u:
                raise SpecError(f"has {g.C.shape[0]} rows", path="links.actuator.decoder.C",
                                expected=f"n_u = {p.n_u} rows (the plant inputs)")
        if self.noise.n != p.n_y:
            raise SpecError(f"has {self.noise.n} channels", path="noise", expected=f"n_y = {p.n_y}")
        if self.disturbance.n != p.n_d:
            raise SpecError(f"has {self.disturbance.n} channels", path="disturbance",
                            expected=f"n_d = {p.n_d} (columns of plant.F)")
        c = self.controller
        n_yhat = p.n_y if f is None else f.C.shape[0]
        n_f = 0 if f is None else f.n_f
        n_g = 0 if a is None or a.decoder is None else a.decoder.n_f
        if isinstance(c, LTIController):
            if c.D.shape != (p.n_u, n_yhat):
                raise SpecError(f"is {c.D.shape[0]}x{c.D.shape[1]}", path="controller.D",
                                expected=f"n_u x n_yhat = {p.n_u}x{n_yhat}")
        else:
            n_aug = p.n_p + n_g + n_f
            if c.K.shape != (p.n_u, n_aug):
                parts = "n_p + n_g + n_f" if n_g else "n_p + n_f"
                raise SpecError(f"is {c.K.shape[0]}x{c.K.shape[1]}", path="controller.K",
                                expected=f"n_u x ({parts}) = {p.n_u}x{n_aug}")
            if c.L.shape[1] != n_yhat:
                raise SpecError(f"has {c.L.shape[1]} columns", path="controller.L",
                                expected=f"n_yhat = {n_yhat}")

    def _fill_defaults(self) -> None:
        """No noise / no disturbance when not given (or None); broadcast encoders sized to
        their link (:meth:`Encoder.for_channels`)."""
        p = self.plant
        if not isinstance(p, Plant):
            return  # _check_part_types says what is wrong
        for key, n in (("noise", p.n_y), ("disturbance", p.n_d)):
            if getattr(self, key) is None or getattr(self, key) is NO_SIGNAL:
                object.__setattr__(self, key, Signal.zero(n))
        if isinstance(self.encoder, Encoder):
            object.__setattr__(self, "encoder", self.encoder.for_channels(p.n_y))
        a = self.actuator
        if isinstance(a, ActuatorLink) and isinstance(a.encoder, Encoder) and a.encoder.broadcast:
            object.__setattr__(self, "actuator", replace(a, encoder=a.encoder.for_channels(p.n_u)))

    @classmethod
    def from_control(cls, plant: object, decoder: object, controller: object, *,
                     thresholds: "ArrayLike | None", **options: Any) -> "ClosedLoop":
        """Build a loop from python-control systems: :func:`spikecert.control_io.loop_from_control`,
        which documents every option."""
        from .control_io import loop_from_control

        return loop_from_control(plant, decoder, controller, thresholds=thresholds, **options)

    def continuous_baseline(self) -> "LinearLoop":
        """The continuous baseline (every link fed continuously) about the target, as a
        linear system with inputs (w, d) and output x_p (:meth:`LinearLoop.to_control`)."""
        from .control_io import linear_loop

        return linear_loop(self, spike_error=False)

    def error_system(self) -> "LinearLoop":
        """The lowered closed loop with the spike errors of every spiking link as inputs
        (e, w, d) and output x_p, about the target (THEORY sections 2 and 7)."""
        from .control_io import linear_loop

        return linear_loop(self, spike_error=True)

    def _check_part_types(self) -> None:
        """Each part must be the model's own type: anything else would fail later as an
        AttributeError far from the mistake."""
        parts: tuple[tuple[str, type | tuple[type, ...], str], ...] = (
            ("plant", Plant, "a spikecert.model.Plant"),
            ("encoder", (Encoder, type(None)), "a spikecert.model.Encoder"),
            ("decoder", (Decoder, type(None)), "a spikecert.model.Decoder"),
            ("controller", (LTIController, ObserverController),
             "a spikecert.model.LTIController or ObserverController (or design_observer_controller(...))"),
            ("noise", Signal, "a spikecert.model.Signal (Signal.zero(n_y) for none)"),
            ("disturbance", Signal, "a spikecert.model.Signal (Signal.zero(n_d) for none)"),
            ("actuator", (ActuatorLink, type(None)), "a spikecert.model.ActuatorLink (None: u = u_c)"),
        )
        for key, kind, expected in parts:
            value = getattr(self, key)
            if isinstance(value, kind):
                continue
            raise SpecError(_type_found(value), path=key, expected=expected + _convert_hint(key, value))
        if not isinstance(self.name, str):
            raise SpecError(_type_found(self.name), path="name", expected="a string")

    @property
    def spiking_links(self) -> tuple[tuple[str, Encoder], ...]:
        """(name, encoder) of every spiking link, sensor first."""
        out: list[tuple[str, Encoder]] = []
        if self.encoder is not None:
            out.append(("sensor", self.encoder))
        if self.actuator is not None and self.actuator.encoder is not None:
            out.append(("actuator", self.actuator.encoder))
        return tuple(out)

    @property
    def link_sizes(self) -> tuple[tuple[str, int], ...]:
        """(name, number of encoded channels) of every spiking link, in stacking order."""
        return tuple((name, enc.n_y) for name, enc in self.spiking_links)

    @property
    def spike_encoder(self) -> Encoder:
        """Every neuron of every spiking link as one encoder (sensor channels first)."""
        return stacked_encoder(tuple(enc for _, enc in self.spiking_links))

    def with_threshold(self, delta: "float | ArrayLike") -> "ClosedLoop":
        """The same loop with the thresholds set to ``delta`` (a number for every neuron of
        every spiking link, or the stacked n x 2 per neuron, sensor rows first), keeping
        the amplitude ratios and the initial potentials as fractions of the threshold."""
        stacked = self.spike_encoder
        th_all = np.broadcast_to(np.asarray(delta, dtype=float), stacked.thresholds.shape).copy()
        new: dict[str, Encoder] = {}
        row = 0
        for name, enc in self.spiking_links:
            th = th_all[row:row + enc.n_y]
            row += enc.n_y
            new[name] = Encoder(thresholds=th, amplitudes=th * enc.ratios,
                                initial_potential=th * enc.initial_potential / enc.thresholds)
        actuator = self.actuator
        if actuator is not None and "actuator" in new:
            actuator = ActuatorLink(encoder=new["actuator"], decoder=actuator.decoder)
        return replace(self, encoder=new.get("sensor"), actuator=actuator)

    def lower(self) -> "LoweredLoop":
        """The numeric closed loop: generic controller form, gain-absorbed decoders,
        and the target equilibrium (THEORY sections 1, 3 (check 0) and 7)."""
        return LoweredLoop.build(self)


def _type_found(value: object) -> str:
    """``is None`` / ``is of type control.StateSpace``, for a part of the wrong type."""
    if value is None:
        return "is None"
    cls = type(value)
    package = cls.__module__.split(".")[0]
    name = cls.__name__ if package in ("builtins", "__main__", "spikecert") else f"{package}.{cls.__name__}"
    return f"is of type {name}"


def _convert_hint(key: str, value: object) -> str:
    """How to turn a python-control system into the plant or the decoder."""
    if type(value).__module__.split(".")[0] != "control":
        return ""
    if key == "plant":
        return ": convert a control.StateSpace or TransferFunction with Plant.from_statespace(sys)"
    if key == "decoder":
        return ": build Decoder(A=sys.A, B=sys.B, C=sys.C) from a control.StateSpace"
    return ""


@dataclass(frozen=True)
class SpikingLink:
    """One spiking link in the coordinates of the lowered loop (THEORY sections 1, 2, 7).

    The link encodes s = ``rows`` X + ``constant`` + ``noise`` w (X the smooth state in
    absolute coordinates, w the measurement noise), and its spikes jump X by
    ``raw_entry`` Gamma (true amplitudes).  In the analysis (encoder gain kappa absorbed,
    amplitude = threshold) the spike error e = s - s_spikes enters as -``entry`` e, so
    X' = (baseline) - entry e; ``offset`` is s at the target.  ``channels`` are the
    link's rows in the stacked encoder.
    """

    name: str
    encoder: Encoder
    channels: slice
    rows: np.ndarray
    constant: np.ndarray
    noise: np.ndarray
    entry: np.ndarray
    raw_entry: np.ndarray
    offset: np.ndarray
    filter: tuple[np.ndarray, np.ndarray, np.ndarray]

    @property
    def n(self) -> int:
        return self.rows.shape[0]


@dataclass(frozen=True)
class LoweredLoop:
    """The closed loop in the generic numeric form of the module docstring.

    The smooth state is X = (x_p, x_g, x_f, x_c): plant, actuator filter (n_g = 0
    without one), sensor filter (n_f = 0 when the controller reads y directly) and
    controller.  ``B_f`` is the sensor decoder input matrix with the encoder gain kappa
    absorbed (B_f diag(kappa) when alpha/Delta = kappa per channel; THEORY section 1),
    ``B_g`` the actuator's likewise, so the encoders can be treated as amplitude =
    threshold everywhere downstream.  ``D_f`` = I when the controller reads y directly
    (else 0), ``D_g`` = I when u = u_c (else 0).  ``G_c``/``H_c`` are ``None`` when the
    controller has no nonlinearity.  ``x_g_eq``, ``x_f_eq``, ``x_c_eq``, ``u_eq`` is
    the target equilibrium (x_p = 0), ``uc_eq`` the controller output there, and
    ``residuals`` the derivatives there (all zero for a consistent spec).  ``links`` are
    the spiking links (:class:`SpikingLink`), sensor first.
    """

    loop: ClosedLoop
    A_p: np.ndarray
    B_p: np.ndarray
    F_p: np.ndarray
    C_p: np.ndarray
    y0: np.ndarray
    A_f: np.ndarray
    B_f: np.ndarray
    C_f: np.ndarray
    A_c: np.ndarray
    B_c: np.ndarray
    C_c: np.ndarray
    D_c: np.ndarray
    u0: np.ndarray
    c0: np.ndarray
    G_c: np.ndarray | None
    H_c: np.ndarray | None
    kappa: np.ndarray
    x_f_eq: np.ndarray
    x_c_eq: np.ndarray
    u_eq: np.ndarray
    residuals: dict
    A_g: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    B_g: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    C_g: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    D_f: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    D_g: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    kappa_u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x_g_eq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    uc_eq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    links: tuple[SpikingLink, ...] = ()

    @property
    def nonlinearity(self) -> Nonlinearity | None:
        return self.loop.plant.nonlinearity

    @property
    def dims(self) -> dict[str, int]:
        out = dict(n_p=self.A_p.shape[0], n_f=self.A_f.shape[0], n_c=self.A_c.shape[0],
                   n_y=self.C_p.shape[0], n_u=self.B_p.shape[1], n_d=self.F_p.shape[1],
                   n_yhat=self.C_f.shape[0])
        if self.A_g.shape[0]:
            out["n_g"] = self.A_g.shape[0]
        return out

    @property
    def sensor_spiking(self) -> bool:
        return self.loop.encoder is not None

    @property
    def actuator_spiking(self) -> bool:
        a = self.loop.actuator
        return a is not None and a.encoder is not None

    @property
    def v1(self) -> bool:
        """The configuration of version-1 specs: a spiking sensor link and u = u_c."""
        return self.sensor_spiking and self.A_g.shape[0] == 0 and not self.actuator_spiking

    @property
    def n(self) -> int:
        return self.A_p.shape[0] + self.A_g.shape[0] + self.A_f.shape[0] + self.A_c.shape[0]

    def initial_state(self, x_p0: np.ndarray, x_f0: np.ndarray, x_c0: np.ndarray,
                      x_g0: np.ndarray | None = None) -> np.ndarray:
        """X(0) in absolute coordinates (the actuator filter at ``x_g0``, default 0: at rest)."""
        x_g0 = np.zeros(self.A_g.shape[0]) if x_g0 is None else x_g0
        return np.concatenate([x_p0, x_g0, x_f0, x_c0])

    def slices(self) -> dict[str, slice]:
        """The blocks of X = (x_p, x_g, x_f, x_c)."""
        n_p, n_g, n_f = self.A_p.shape[0], self.A_g.shape[0], self.A_f.shape[0]
        return dict(p=slice(0, n_p), g=slice(n_p, n_p + n_g), f=slice(n_p + n_g, n_p + n_g + n_f),
                    c=slice(n_p + n_g + n_f, self.n))

    @property
    def x_eq(self) -> np.ndarray:
        """The target X_eq = (0, x_g_eq, x_f_eq, x_c_eq)."""
        return np.concatenate([np.zeros(self.A_p.shape[0]), self.x_g_eq, self.x_f_eq, self.x_c_eq])

    @property
    def spike_encoder(self) -> Encoder:
        return self.loop.spike_encoder

    @classmethod
    def build(cls, loop: ClosedLoop) -> "LoweredLoop":
        p, f, c = loop.plant, loop.decoder, loop.controller
        n_p, n_u, n_y = p.n_p, p.n_u, p.n_y
        enc = loop.encoder
        kappa = enc.gain if enc is not None else np.ones(n_y)
        if f is None:  # the controller reads y directly
            A_f, B_f, C_f, D_f = np.zeros((0, 0)), np.zeros((0, n_y)), np.zeros((n_y, 0)), np.eye(n_y)
        else:
            A_f, B_f, C_f, D_f = f.A, f.B * kappa[None, :], f.C, np.zeros((f.C.shape[0], n_y))
        a = loop.actuator
        g = None if a is None else a.decoder
        kappa_u = a.encoder.gain if a is not None and a.encoder is not None else np.ones(n_u)
        if g is None:  # u = u_c
            A_g, B_g, C_g, D_g = np.zeros((0, 0)), np.zeros((0, n_u)), np.zeros((n_u, 0)), np.eye(n_u)
        else:
            A_g, B_g, C_g, D_g = g.A, g.B * kappa_u[None, :], g.C, np.zeros((n_u, n_u))
        n_f, n_g = A_f.shape[0], A_g.shape[0]
        y_off = D_f @ p.y0  # the offset of y_hat that does not come through a filter
        G_c: np.ndarray | None = None
        H_c: np.ndarray | None = None
        if isinstance(c, LTIController):
            A_c, B_c, C_c, D_c, u0 = c.A, c.B, c.C, c.D, c.u0
            c0 = np.zeros(A_c.shape[0])
        else:
            A_cont, B_cont, C_cont = series_pair(p.A, p.B, p.C, A_g, B_g, C_g, A_f, B_f, C_f)
            A_c = A_cont + B_cont @ c.K - c.L @ C_cont
            B_c, C_c, D_c = c.L, c.K, np.zeros((n_u, C_f.shape[0]))
            # u0 is the plant input at the target: through an actuator filter the
            # controller output there is G(0)^-1 u0, less what K feeds back of x_g_eq.
            u0 = c.u0
            psi_part = np.concatenate([p.psi0(), np.zeros(n_g), B_f @ p.y0])
            if n_g:
                uc_star = np.linalg.lstsq(-C_g @ np.linalg.lstsq(A_g, B_g, rcond=None)[0], c.u0, rcond=None)[0]
                xg_star = -np.linalg.lstsq(A_g, B_g @ uc_star, rcond=None)[0]
                u0 = uc_star - c.K[:, n_p:n_p + n_g] @ xg_star
            c0 = B_cont @ u0 + psi_part - c.L @ y_off  # y_off = 0 with a sensor filter (version 1)
            nl = p.nonlinearity
            if nl is not None and c.copy_nonlinearity:
                G_c = np.vstack([nl.G, np.zeros((n_g + n_f, nl.m))])
                H_c = np.hstack([nl.H, np.zeros((nl.m, n_g + n_f))])
        # Target equilibrium: x_p = 0, filters and controller at rest (check 0).
        x_f_eq = -np.linalg.lstsq(A_f, B_f @ p.y0, rcond=None)[0] if n_f else np.zeros(0)
        yhat_eq = C_f @ x_f_eq + y_off if f is None else C_f @ x_f_eq
        if isinstance(c, ObserverController):
            if n_g:
                # x_g' = A_g x_g + B_g (K_g x_g + K_f x_f_eq + u0) = 0
                K_g, K_f = c.K[:, n_p:n_p + n_g], c.K[:, n_p + n_g:]
                x_g_eq = -np.linalg.lstsq(A_g + B_g @ K_g, B_g @ (K_f @ x_f_eq + u0), rcond=None)[0]
            else:
                x_g_eq = np.zeros(0)
            x_c_eq = np.concatenate([np.zeros(n_p), x_g_eq, x_f_eq])
        elif A_c.shape[0]:
            x_c_eq = -np.linalg.lstsq(A_c, B_c @ yhat_eq + c0, rcond=None)[0]
        else:
            x_c_eq = np.zeros(0)
        uc_eq = C_c @ x_c_eq + D_c @ yhat_eq + u0
        if not isinstance(c, ObserverController):
            x_g_eq = -np.linalg.lstsq(A_g, B_g @ uc_eq, rcond=None)[0] if n_g else np.zeros(0)
        u_eq = C_g @ x_g_eq + D_g @ uc_eq if n_g else uc_eq
        r_c = A_c @ x_c_eq + B_c @ yhat_eq + c0
        nl = p.nonlinearity
        if G_c is not None and H_c is not None and nl is not None:  # the controller's copy of psi
            r_c = r_c + G_c @ (nl.phi_values(H_c @ x_c_eq) - nl.phi0())
        residuals = {"plant": p.B @ u_eq + p.psi0(), "decoder": A_f @ x_f_eq + B_f @ p.y0, "controller": r_c}
        if n_g:
            residuals["actuator"] = A_g @ x_g_eq + B_g @ uc_eq
        low = cls(
            loop=loop, A_p=p.A, B_p=p.B, F_p=p.F, C_p=p.C, y0=p.y0, A_f=frozen(A_f), B_f=frozen(B_f),
            C_f=frozen(C_f), A_c=frozen(A_c), B_c=frozen(B_c), C_c=frozen(C_c), D_c=frozen(D_c),
            u0=frozen(u0), c0=frozen(c0),
            G_c=None if G_c is None else frozen(G_c), H_c=None if H_c is None else frozen(H_c),
            kappa=frozen(kappa), x_f_eq=frozen(x_f_eq), x_c_eq=frozen(x_c_eq),
            u_eq=frozen(u_eq), residuals={k: frozen(v) for k, v in residuals.items()},
            A_g=frozen(A_g), B_g=frozen(B_g), C_g=frozen(C_g), D_f=frozen(D_f), D_g=frozen(D_g),
            kappa_u=frozen(kappa_u), x_g_eq=frozen(x_g_eq), uc_eq=frozen(uc_eq),
        )
        return replace(low, links=low._spiking_links())

    def signal_rows(self) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The signals of the loop as affine maps of X (absolute coordinates) and w:
        name -> (rows, constant, noise matrix) for ``y`` (plant output), ``yhat``
        (controller input), ``uc`` (controller output) and ``u`` (plant input)."""
        sl = self.slices()
        n, n_y = self.n, self.C_p.shape[0]
        Y = np.zeros((n_y, n))
        Y[:, sl["p"]] = self.C_p
        Yhat = np.zeros((self.C_f.shape[0], n))
        Yhat[:, sl["p"]] = self.D_f @ self.C_p
        Yhat[:, sl["f"]] = self.C_f
        Uc = np.zeros((self.C_c.shape[0], n))
        Uc[:, sl["p"]] = self.D_c @ self.D_f @ self.C_p
        Uc[:, sl["f"]] = self.D_c @ self.C_f
        Uc[:, sl["c"]] = self.C_c
        U = self.D_g @ Uc
        U[:, sl["g"]] = self.C_g
        yhat0, noise_yhat = self.D_f @ self.y0, self.D_f
        uc0 = self.D_c @ yhat0 + self.u0
        return dict(y=(Y, self.y0, np.eye(n_y)), yhat=(Yhat, yhat0, noise_yhat),
                    uc=(Uc, uc0, self.D_c @ noise_yhat), u=(U, self.D_g @ uc0, self.D_g @ self.D_c @ noise_yhat))

    def baseline_form(self) -> dict[str, np.ndarray]:
        """The continuous baseline X' = M X + k + B_w w + B_d d + (nonlinear terms), in
        absolute coordinates (every link fed continuously), with ``M``, ``k``, ``B_w``,
        ``B_d``."""
        sl = self.slices()
        P, G, F, C = sl["p"], sl["g"], sl["f"], sl["c"]
        n = self.n
        M = np.zeros((n, n))
        k = np.zeros(n)
        sig = self.signal_rows()
        Y, _, _ = sig["y"]
        if self.v1:  # the products in the order of version 0.1 (bit-identical results)
            M[P, P] = self.A_p
            M[P, F] = self.B_p @ self.D_c @ self.C_f
            M[P, C] = self.B_p @ self.C_c
        else:
            U, u_const, _ = sig["u"]
            M[P, :] = self.B_p @ U
            M[P, P] += self.A_p
            k[P] = self.B_p @ u_const
        Uc, uc0, uc_w = sig["uc"]
        Yhat, yhat0, yhat_w = sig["yhat"]
        M[G, :] = self.B_g @ Uc
        M[G, G] += self.A_g
        M[F, P] = self.B_f @ self.C_p
        M[F, F] = self.A_f
        M[C, :] = self.B_c @ Yhat
        M[C, C] = self.A_c if self.v1 else M[C, C] + self.A_c
        if self.v1:
            k[P] = self.B_p @ self.u0
        k[P] = k[P] + self.loop.plant.psi0()
        k[G] = self.B_g @ uc0
        k[F] = self.B_f @ self.y0
        k[C] = self.c0 + self.B_c @ yhat0
        B_w = np.zeros((n, self.C_p.shape[0]))
        B_w[P] = self.B_p @ sig["u"][2]
        B_w[G] = self.B_g @ uc_w
        B_w[F] = self.B_f
        B_w[C] = self.B_c @ yhat_w
        B_d = np.zeros((n, self.F_p.shape[1]))
        B_d[P] = self.F_p
        return dict(M=M, k=k, B_w=B_w, B_d=B_d)

    def _spiking_links(self) -> tuple[SpikingLink, ...]:
        sl = self.slices()
        sig = self.signal_rows()
        x_eq = self.x_eq
        out = []
        row = 0
        for name, enc in self.loop.spiking_links:
            if name == "sensor":
                rows, const, noise = sig["y"]
                block, A, B, C = sl["f"], self.A_f, self.B_f, self.C_f
                dec = self.loop.decoder
            else:
                rows, const, noise = sig["uc"]
                block, A, B, C = sl["g"], self.A_g, self.B_g, self.C_g
                act = self.loop.actuator
                dec = None if act is None else act.decoder
            assert dec is not None  # a spiking link has a decoder (ClosedLoop checks it)
            entry = np.zeros((self.n, enc.n_y))
            entry[block] = B
            raw = np.zeros((self.n, enc.n_y))
            raw[block] = dec.B
            out.append(SpikingLink(name=name, encoder=enc, channels=slice(row, row + enc.n_y), rows=frozen(rows),
                                   constant=frozen(np.asarray(const, float)), noise=frozen(np.asarray(noise, float)),
                                   entry=frozen(entry), raw_entry=frozen(raw),
                                   offset=frozen(rows @ x_eq + const), filter=(A, B, C)))
            row += enc.n_y
        return tuple(out)

    def spike_entry(self) -> np.ndarray:
        """B_e: the columns through which every link's spike error enters X (stacked)."""
        if not self.links:
            return np.zeros((self.n, 0))
        return np.hstack([lk.entry for lk in self.links])

    def linear_blocks(self) -> dict[str, np.ndarray]:
        """Linear part of Sigma_cont = (x_p, x_gn, x_fn, x_c) about the equilibrium
        (THEORY sections 2 and 7), with its input matrices.

        Returns ``A`` (closed loop), ``B_d`` (disturbance), ``B_w`` (noise), ``B_e``
        (the spike errors of every spiking link, stacked: X' = ... - B_e e), ``B_v`` (a
        perturbation v added to y_hat at the controller: y_hat = C_f x_fn + v; the
        sensor spike error is v = -y_hat_e and the filtered noise v = C_f x_fw),
        ``B_vu`` (a perturbation added to the plant input u: the actuator spike error
        is -u_hat_e), ``C_xp`` (selects x_p).
        """
        form = self.baseline_form()
        sl = self.slices()
        n = self.n
        n_p = self.A_p.shape[0]
        B_v = np.zeros((n, self.C_f.shape[0]))
        B_v[sl["p"]] = self.B_p @ self.D_g @ self.D_c if not self.v1 else self.B_p @ self.D_c
        B_v[sl["g"]] = self.B_g @ self.D_c
        B_v[sl["c"]] = self.B_c
        B_vu = np.zeros((n, self.B_p.shape[1]))
        B_vu[sl["p"]] = self.B_p
        C_xp = np.zeros((n_p, n))
        C_xp[:, sl["p"]] = np.eye(n_p)
        return dict(A=form["M"], B_d=form["B_d"], B_w=form["B_w"], B_e=self.spike_entry(), B_v=B_v, B_vu=B_vu,
                    C_xp=C_xp)

    def nonlinear_channels(self) -> list[dict]:
        """Sector/incremental terms of Sigma_cont for the S-procedure (THEORY section 4).

        Each entry: ``G`` (column into the full state), ``H`` (row of the full state),
        ``L`` (bound |term| <= L |H x|), ``kind`` ('sector' or 'incremental').
        psi(x_p) - psi(0) = G phi~(H x_p) appears in the plant and, when the controller
        carries a copy, again in the controller together with the increment
        phi~(H_c x_c) - phi~(H x_p), bounded by L |H_c x_c - H x_p|.
        """
        nl = self.nonlinearity
        if nl is None:
            return []
        sl = self.slices()
        n = self.n
        out = []
        for j in range(nl.m):
            g_plant, h_plant = np.zeros(n), np.zeros(n)
            g_plant[sl["p"]], h_plant[sl["p"]] = nl.G[:, j], nl.H[j]
            if self.G_c is None or self.H_c is None:
                out.append(dict(G=g_plant, H=h_plant, L=float(nl.lipschitz[j]), kind="sector"))
                continue
            g_ctrl, h_inc = np.zeros(n), np.zeros(n)
            g_ctrl[sl["c"]] = self.G_c[:, j]
            out.append(dict(G=g_plant + g_ctrl, H=h_plant, L=float(nl.lipschitz[j]), kind="sector"))
            h_inc[sl["p"]] = -nl.H[j]
            h_inc[sl["c"]] = self.H_c[j]
            out.append(dict(G=g_ctrl, H=h_inc, L=float(nl.lipschitz[j]), kind="incremental"))
        return out

    def augmented_pair(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A_cont, B_cont, C_cont) of THEORY sections 3.6 and 7: the series connection
        actuator filter -> plant -> sensor filter (:func:`spikecert.linalg.series_pair`)."""
        return series_pair(self.A_p, self.B_p, self.C_p, self.A_g, self.B_g, self.C_g, self.A_f, self.B_f,
                           self.C_f)

    def deviation(self, x_p0: np.ndarray, x_f0: np.ndarray, x_c0: np.ndarray,
                  x_g0: np.ndarray | None = None) -> np.ndarray:
        """The full Sigma_cont state's deviation from the target at t = 0 (the actuator
        filter starts at ``x_g0``, default 0: at rest)."""
        x_g0 = np.zeros(self.A_g.shape[0]) if x_g0 is None else x_g0
        return np.concatenate([x_p0, x_g0 - self.x_g_eq, x_f0 - self.x_f_eq, x_c0 - self.x_c_eq])


#: A spec's [simulation] table without ``horizon`` runs this long (s) ...
DEFAULT_HORIZON = 10.0
#: ... and without ``window`` measures over [DEFAULT_WINDOW_START * horizon, horizon].
DEFAULT_WINDOW_START = 0.9


def window_for(window: tuple[float, float], horizon: float, new_horizon: float) -> tuple[float, float]:
    """The metric window of a run of ``new_horizon`` instead of ``horizon``.

    A window that ends at the end of the run (the spec's "last part of the run", the
    default [0.9 T, T]) moves with it, keeping its place as a fraction of the run
    ([9, 10] of 10 s is [90, 100] of 100 s); a window inside the run stays where it is while
    it fits, else it becomes the last tenth."""
    w0, w1 = float(window[0]), float(window[1])
    T = float(new_horizon)
    if T == float(horizon):
        return (w0, w1)
    if w1 == float(horizon):
        return (w0 / float(horizon) * T, T)
    return (w0, w1) if w1 <= T else (DEFAULT_WINDOW_START * T, T)


@dataclass(frozen=True)
class SimulationSettings:
    """What ``simulate`` runs: horizon, metric window, initial conditions."""

    horizon: float
    window: tuple[float, float]
    initial_conditions: np.ndarray  # (n_ic, n_p)
    x_f0: np.ndarray
    x_c0: np.ndarray
    figure_initial_condition: np.ndarray | None = None


@dataclass(frozen=True)
class Study:
    """A spec as loaded: the closed loop for each threshold to analyse, and settings.

    ``loops[k]`` is the loop at the k-th threshold of the spec.  :attr:`cases` is the
    list every stage works through: the continuous baseline, then one
    :class:`~spikecert.cases.Case` per loop, built once here.
    """

    name: str
    loops: tuple[ClosedLoop, ...]
    simulation: SimulationSettings | None
    source: str | None = None
    sha256: str | None = None
    resolved: dict = field(default_factory=dict)
    cases: tuple[Case, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.loops:
            raise SpecError("has no loop", path="analysis.thresholds", file=self.source,
                            expected="at least one threshold to analyse")
        spiking = [Case.spiking(loop) for loop in self.loops]
        seen: dict = {}
        for k, case in enumerate(spiking):
            if case.key in seen:
                raise SpecError(f"lists {case.label} twice (entries {seen[case.key]} and {k})",
                                path="analysis.thresholds", file=self.source,
                                expected="each threshold once")
            seen[case.key] = k
        object.__setattr__(self, "cases", (Case.continuous_of(self.loops[0]), *spiking))

    @classmethod
    def from_loop(cls, loop: ClosedLoop, simulation: SimulationSettings | None = None) -> "Study":
        """The study of one loop built in Python: its own thresholds and the baseline.

        Its ``sha256`` is :func:`loop_fingerprint` of the loop (a loop has no file), so a
        certificate of one loop is told apart from another's."""
        return cls(name=loop.name, loops=(loop,), simulation=simulation, sha256=loop_fingerprint(loop))

    @property
    def thresholds(self) -> tuple[Threshold, ...]:
        """The thresholds of the spiking cases, in the spec's order."""
        return tuple(c.threshold for c in self.cases if c.threshold is not None)

    @property
    def deltas(self) -> tuple:
        """The thresholds in the user's form: a number when all neurons are equal, else
        the per-neuron n_y x 2 tuple (for tables and comparisons in tests)."""
        return tuple(t.key if t.uniform is None else t.uniform for t in self.thresholds)

    @property
    def spiking_cases(self) -> tuple[Case, ...]:
        return self.cases[1:]

    def with_simulation(self, *, initial_conditions: ArrayLike | None = None, horizon: float | None = None,
                        window: "tuple[float, float] | None" = None, x_f0: ArrayLike | None = None,
                        x_c0: ArrayLike | None = None) -> "Study":
        """The same study with these simulation settings in place of the spec's (the
        Python API's ``certify`` / ``simulate`` keywords).  What is not given keeps the
        spec's value, else the default of a spec's ``[simulation]`` table without it:
        horizon 10 s, the window its last tenth (also when the spec's window no longer
        fits the horizon), x_p(0) = 0, x_f(0) = 0, x_c(0) = 0.  With nothing given, the
        study itself.

        Raises
        ------
        SpecError
            For a horizon that is not positive, a window outside [0, horizon], initial
            conditions that are not rows of n_p numbers, x_f0 / x_c0 of the wrong size.
        """
        given = (initial_conditions, horizon, window, x_f0, x_c0)
        if all(v is None for v in given):
            return self
        base = self.simulation
        low = self.loops[0].lower()
        n_p, n_f, n_c = low.A_p.shape[0], low.A_f.shape[0], low.A_c.shape[0]
        T = float(horizon) if horizon is not None else base.horizon if base is not None else DEFAULT_HORIZON
        if not (math.isfinite(T) and T > 0):
            raise SpecError("must be finite and positive", path="horizon", found=horizon)
        if window is not None:
            win = as_vector(window, size=2, name="window")
            if not 0 <= win[0] < win[1] <= T:
                raise SpecError("is not inside [0, horizon]", path="window", found=win.tolist(),
                                expected=f"[t0, t1] with 0 <= t0 < t1 <= {T:g}")
            w = (float(win[0]), float(win[1]))
        elif base is not None:
            w = window_for(base.window, base.horizon, T)
        else:
            w = (DEFAULT_WINDOW_START * T, T)
        fig = None if base is None else base.figure_initial_condition
        if initial_conditions is not None:
            ics = as_matrix(np.atleast_2d(np.asarray(initial_conditions, dtype=float)), shape=(None, n_p),
                            name="initial_conditions")
            if not np.all(np.isfinite(ics)):
                raise SpecError("has a value that is not finite", path="initial_conditions",
                                expected="finite initial plant states")
            fig = None
        else:
            ics = base.initial_conditions if base is not None else np.zeros((1, n_p))

        def start(value: ArrayLike | None, n: int, name: str, kept: np.ndarray | None) -> np.ndarray:
            if value is None:
                return kept if kept is not None else np.zeros(n)
            full = np.full(n, np.asarray(value, dtype=float)) if np.ndim(value) == 0 else value
            return as_vector(full, size=n, name=name)

        sim = SimulationSettings(horizon=T, window=w, initial_conditions=ics,
                                 x_f0=start(x_f0, n_f, "x_f0", None if base is None else base.x_f0),
                                 x_c0=start(x_c0, n_c, "x_c0", None if base is None else base.x_c0),
                                 figure_initial_condition=fig)
        return replace(self, simulation=sim)

    def initial_deviations(self) -> np.ndarray | None:
        """The deviation X0 from the target of every initial condition of the study, the
        figure run included (rows); None without simulation settings."""
        sim = self.simulation
        if sim is None:
            return None
        low = self.loops[0].lower()
        x0s = list(sim.initial_conditions)
        if sim.figure_initial_condition is not None:
            x0s.append(sim.figure_initial_condition)
        return np.array([low.deviation(x0, sim.x_f0, sim.x_c0) for x0 in x0s])

    def initial_deviation_max(self) -> float | None:
        """max |X0| over :meth:`initial_deviations` (a certificate's ``initial_deviation_max``)."""
        x0s = self.initial_deviations()
        return None if x0s is None else float(max(float(np.linalg.norm(x)) for x in x0s))

    def with_thresholds(self, deltas: "list[float] | None") -> "Study":
        """The same study at other thresholds (all neurons equal, e.g. ``--delta``); the
        amplitude ratios and initial potentials keep their fractions of the threshold.
        ``None`` returns the study itself."""
        if deltas is None:
            return self
        return replace(self, loops=tuple(self.loops[0].with_threshold(d) for d in deltas))


def loop_fingerprint(loop: ClosedLoop) -> str:
    """sha256 of every number, expression and name that defines ``loop``: two loops with
    the same fingerprint certify and simulate alike (the ``spec_sha256`` of a loop built in
    Python)."""
    import hashlib

    h = hashlib.sha256()

    def feed(value: object) -> None:
        if isinstance(value, np.ndarray):
            arr = np.ascontiguousarray(value, dtype=float)
            h.update(f"array{arr.shape}".encode())
            h.update(arr.tobytes())
        elif isinstance(value, Expr):
            h.update(f"expr({value.to_source()})".encode())
        elif isinstance(value, dict):
            h.update(b"dict")
            for key in sorted(value, key=str):
                feed(str(key))
                feed(value[key])
        elif isinstance(value, (tuple, list)):
            h.update(f"seq{len(value)}".encode())
            for item in value:
                feed(item)
        elif hasattr(value, "__dataclass_fields__"):
            h.update(type(value).__name__.encode())
            for name in value.__dataclass_fields__:
                feed(getattr(value, name))
        else:
            h.update(f"{type(value).__name__}:{value!r}".encode())

    feed(loop)
    return h.hexdigest()
