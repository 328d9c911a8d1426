"""The parts of the loop: the plant (with its nonlinearity), a decoder filter and the
controllers (THEORY section 1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, TypedDict, Unpack

import numpy as np
from numpy.typing import ArrayLike

from .._matrix import as_matrix, as_vector, frozen
from ..errors import SpecError
from ..expr import Expr
from ._checks import _check_expr, _names

if TYPE_CHECKING:  # pragma: no cover
    import control

__all__ = ["Nonlinearity", "Plant", "Decoder", "LTIController", "ObserverController"]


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
        from ..control_io import system_names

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
        from ..control_io import plant_to_control

        return plant_to_control(self)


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
        from ..control_io import decoder_to_control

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
