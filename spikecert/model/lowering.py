"""The numeric form of the closed loop that certify and simulate work from (THEORY
sections 1, 3 (check 0) and 7): :class:`LoweredLoop`, built by :meth:`ClosedLoop.lower`."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from .._matrix import frozen
from ..linalg import series_pair
from .links import Encoder
from .parts import LTIController, Nonlinearity, ObserverController

if TYPE_CHECKING:  # pragma: no cover
    from .loop import ClosedLoop

__all__ = ["SpikingLink", "LoweredLoop"]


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
