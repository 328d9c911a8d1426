"""The numeric form of the closed loop that certify and simulate work from (THEORY
sections 1, 3 (check 0) and 7): :class:`LoweredLoop`, built by :meth:`ClosedLoop.lower`.

The loop's signals are affine maps of the smooth state X and the noise w
(:meth:`LoweredLoop.signal_rows`); each link maps its source signal to its destination,
destination = C x_link + D source, its filter fed B source (continuous) or jumping by
B_raw Gamma at its spikes (:class:`LoweredLink`).  Nothing here asks which link is the
sensor: the links are found by their roles' signals.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from .._matrix import frozen
from ..linalg import series_pair
from .encoders import AbstractEncoder
from .links import Link, Role
from .parts import LTIController, Nonlinearity, ObserverController

if TYPE_CHECKING:  # pragma: no cover
    from .loop import ClosedLoop

__all__ = ["LoweredLink", "SpikingLink", "LoweredLoop"]

Affine = tuple[np.ndarray, np.ndarray, np.ndarray]  # (rows, constant, noise matrix) of a signal


@dataclass(frozen=True)
class LoweredLink:
    """One link in the coordinates of the lowered loop (THEORY sections 1, 2, 7).

    The link carries its source signal s = ``rows`` X + ``constant`` + ``noise`` w (X the
    smooth state in absolute coordinates, w the measurement noise) to its destination
    C x + D s through its filter x' = A x + B s (``filter`` = (A, B, C), B with the
    encoder gain kappa absorbed; ``direct`` = D, the identity for a link without a filter,
    else zero).  Spiking, its filter is fed the spikes instead: they jump X by
    ``raw_entry`` Gamma (``raw_B``, true amplitudes); in the analysis (gain absorbed,
    amplitude = threshold) the spike error e = s - s_spikes enters as -``entry`` e, so
    X' = (baseline) - entry e.  ``offset`` is s at the target, ``x_eq`` the filter's state
    there, ``block`` its state's place in X and ``channels`` its rows in the stacked
    encoder (None for a continuous link).
    """

    name: str
    role: Role
    encoder: AbstractEncoder | None
    channels: slice | None
    filter: tuple[np.ndarray, np.ndarray, np.ndarray]
    direct: np.ndarray
    raw_B: np.ndarray
    kappa: np.ndarray
    block: slice
    x_eq: np.ndarray
    rows: np.ndarray
    constant: np.ndarray
    noise: np.ndarray
    entry: np.ndarray
    raw_entry: np.ndarray
    offset: np.ndarray

    @property
    def n(self) -> int:
        """Its channels: the size of its source signal."""
        return self.rows.shape[0]

    @property
    def n_x(self) -> int:
        """Its filter's states (0 for a direct link)."""
        return self.filter[0].shape[0]

    @property
    def spiking(self) -> bool:
        return self.encoder is not None


#: The name of 0.2 for a spiking link of the lowered loop.
SpikingLink = LoweredLink


def _filter_of(link: Link, n_in: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B kappa, C, D, kappa) of a link whose source has ``n_in`` channels: its decoder
    with the encoder gain absorbed (THEORY section 1), or the direct feed D = I."""
    enc, f = link.encoder, link.decoder
    kappa = enc.gain if enc is not None else np.ones(n_in)
    if f is None:  # the destination is the source itself
        return np.zeros((0, 0)), np.zeros((0, n_in)), np.zeros((n_in, 0)), np.eye(n_in), kappa
    return f.A, f.B * kappa[None, :], f.C, np.zeros((f.C.shape[0], n_in)), kappa


def _through(source: Affine, D: np.ndarray, C: np.ndarray, block: slice) -> Affine:
    """A link's destination C x + D s as an affine map of X, from its source's."""
    R, k, N = source
    rows = D @ R
    rows[:, block] = C
    return rows, D @ k, D @ N


@dataclass(frozen=True)
class LoweredLoop:
    """The closed loop in the generic numeric form of the module docstring.

    The smooth state is X = (x_p, filters, x_c): the plant, the filter of each link in
    the order of :meth:`ClosedLoop.state_order` (X = (x_p, x_g, x_f, x_c): the plant
    input's, then the controller input's), and the controller.  ``G_c``/``H_c`` are
    ``None`` when the controller has no nonlinearity.  ``x_c_eq``, ``u_eq`` (with each
    link's ``x_eq``) is the target equilibrium (x_p = 0), ``uc_eq`` the controller output
    there, and ``residuals`` the derivatives there (all zero for a consistent spec), by
    block: ``plant``, each link's filter (its role's ``residual`` name), ``controller``.
    ``links`` holds every link of the loop (:class:`LoweredLink`), in the loop's order.
    """

    loop: ClosedLoop
    A_p: np.ndarray
    B_p: np.ndarray
    F_p: np.ndarray
    C_p: np.ndarray
    y0: np.ndarray
    A_c: np.ndarray
    B_c: np.ndarray
    C_c: np.ndarray
    D_c: np.ndarray
    u0: np.ndarray
    c0: np.ndarray
    G_c: np.ndarray | None
    H_c: np.ndarray | None
    x_c_eq: np.ndarray
    u_eq: np.ndarray
    uc_eq: np.ndarray
    residuals: dict
    links: tuple[LoweredLink, ...]

    @property
    def nonlinearity(self) -> Nonlinearity | None:
        return self.loop.plant.nonlinearity

    def link(self, name: str) -> LoweredLink:
        """The link named ``name`` (KeyError for another name)."""
        for lk in self.links:
            if lk.name == name:
                return lk
        raise KeyError(name)

    def link_into(self, destination: str) -> LoweredLink:
        """The link whose decoded signal is ``destination`` (``yhat``, ``u``)."""
        return next(lk for lk in self.links if lk.role.destination == destination)

    def state_order(self) -> tuple[LoweredLink, ...]:
        """The links in the order of their filter states in X."""
        return tuple(sorted(self.links, key=lambda lk: lk.block.start))

    @property
    def spiking(self) -> tuple[LoweredLink, ...]:
        """The spiking links, in stacking order (their ``channels``)."""
        return tuple(lk for lk in self.links if lk.spiking)

    @property
    def seed_structure(self) -> bool:
        """The loop of THEORY sections 1-6 (the seed): the only link with dynamics is a
        spiking link into the controller input, and the plant input is the controller
        output (u = u_c).  Section 7 treats the others; some results are stated for this
        structure only (the small-gain test, the limsup refinements of 4.2)."""
        return self.link_into("yhat").spiking and all(lk.n_x == 0 and not lk.spiking for lk in self.links
                                                      if lk.role.destination != "yhat")

    @property
    def dims(self) -> dict[str, int]:
        """n_p, the filters' n_f, ... (a link's listed when it has states or its role says
        so), n_c, n_y, n_u, n_d and n_yhat."""
        listed = [lk for lk in self.links if lk.role.listed_empty]
        out = dict(n_p=self.A_p.shape[0], **{f"n_{lk.role.symbol}": lk.n_x for lk in listed})
        out.update(n_c=self.A_c.shape[0], n_y=self.C_p.shape[0], n_u=self.B_p.shape[1], n_d=self.F_p.shape[1],
                   n_yhat=self.link_into("yhat").filter[2].shape[0])
        out.update({f"n_{lk.role.symbol}": lk.n_x for lk in self.links if lk not in listed and lk.n_x})
        return out

    @property
    def n(self) -> int:
        return self.A_p.shape[0] + sum(lk.n_x for lk in self.links) + self.A_c.shape[0]

    def _filter_states(self, given: dict[str, np.ndarray | None], default: str) -> list[np.ndarray]:
        """Each link's filter state in X order from ``given`` (by role symbol; None or
        absent: its ``default``, "rest" = 0 or "eq" = its equilibrium)."""
        out = []
        for lk in self.state_order():
            value = given.get(lk.role.symbol)
            out.append(np.asarray(value, float) if value is not None else
                       (np.zeros(lk.n_x) if default == "rest" else lk.x_eq))
        return out

    def initial_state(self, x_p0: np.ndarray, x_f0: np.ndarray, x_c0: np.ndarray,
                      x_g0: np.ndarray | None = None) -> np.ndarray:
        """X(0) in absolute coordinates (the plant-input filter at ``x_g0``, default 0: at rest)."""
        return np.concatenate([x_p0, *self._filter_states(dict(f=x_f0, g=x_g0), "rest"), x_c0])

    def slices(self) -> dict[str, slice]:
        """The blocks of X = (x_p, x_g, x_f, x_c): ``p``, each link's filter by its role's
        symbol, ``c``."""
        n_p = self.A_p.shape[0]
        return dict(p=slice(0, n_p), **{lk.role.symbol: lk.block for lk in self.state_order()},
                    c=slice(self.n - self.A_c.shape[0], self.n))

    @property
    def x_eq(self) -> np.ndarray:
        """The target X_eq = (0, the filters' x_eq, x_c_eq)."""
        return np.concatenate([np.zeros(self.A_p.shape[0]), *(lk.x_eq for lk in self.state_order()), self.x_c_eq])

    @property
    def spike_encoder(self) -> AbstractEncoder:
        return self.loop.spike_encoder

    @classmethod
    def build(cls, loop: ClosedLoop) -> "LoweredLoop":
        p, c = loop.plant, loop.controller
        n_p, n_u = p.n_p, p.n_u
        sensor, to_u = loop.link_into("yhat"), loop.link_into("u")  # into the controller, into the plant
        A_f, B_f, C_f, D_f, kappa = _filter_of(sensor, loop.signal_size(sensor.the_role.source))
        A_g, B_g, C_g, D_g, kappa_u = _filter_of(to_u, loop.signal_size(to_u.the_role.source))
        f = sensor.decoder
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
            # u0 is the plant input at the target: through a plant-input filter the
            # controller output there is G(0)^-1 u0, less what K feeds back of x_g_eq.
            u0 = c.u0
            psi_part = np.concatenate([p.psi0(), np.zeros(n_g), B_f @ p.y0])
            if n_g:
                uc_star = np.linalg.lstsq(-C_g @ np.linalg.lstsq(A_g, B_g, rcond=None)[0], c.u0, rcond=None)[0]
                xg_star = -np.linalg.lstsq(A_g, B_g @ uc_star, rcond=None)[0]
                u0 = uc_star - c.K[:, n_p:n_p + n_g] @ xg_star
            c0 = B_cont @ u0 + psi_part - c.L @ y_off  # y_off = 0 with a controller-input filter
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
        residuals = {"plant": p.B @ u_eq + p.psi0()}
        # each filter's: A x_eq + B (its source at the target: y0, u_c*); a role that documents
        # list when empty first (the sensor's, as in version 1), then the controller's, then the others'
        filters = ((sensor, A_f, B_f, x_f_eq, p.y0), (to_u, A_g, B_g, x_g_eq, uc_eq))
        residuals.update({lk.the_role.residual: A @ x_eq + B @ s_eq for lk, A, B, x_eq, s_eq in filters
                          if lk.the_role.listed_empty})
        residuals["controller"] = r_c
        residuals.update({lk.the_role.residual: A @ x_eq + B @ s_eq for lk, A, B, x_eq, s_eq in filters
                          if not lk.the_role.listed_empty and A.shape[0]})
        # The filters' blocks of X, in state order: the plant input's, then the controller input's.
        blocks = {to_u.name: slice(n_p, n_p + n_g), sensor.name: slice(n_p + n_g, n_p + n_g + n_f)}
        parts = {sensor.name: (A_f, B_f, C_f, D_f, kappa, x_f_eq), to_u.name: (A_g, B_g, C_g, D_g, kappa_u, x_g_eq)}
        empty = np.zeros((0, 0))
        drafts = []
        for lk in loop.links:
            A, B, C, D, k, x_eq = parts[lk.name]
            raw = np.zeros((0, B.shape[1])) if lk.decoder is None else lk.decoder.B
            drafts.append(LoweredLink(
                name=lk.name, role=lk.the_role, encoder=lk.encoder, channels=None,
                filter=(frozen(A), frozen(B), frozen(C)), direct=frozen(D), raw_B=frozen(np.asarray(raw, float)),
                kappa=frozen(k), block=blocks[lk.name], x_eq=frozen(x_eq), rows=empty, constant=empty, noise=empty,
                entry=empty, raw_entry=empty, offset=empty))
        low = cls(
            loop=loop, A_p=p.A, B_p=p.B, F_p=p.F, C_p=p.C, y0=p.y0, A_c=frozen(A_c), B_c=frozen(B_c),
            C_c=frozen(C_c), D_c=frozen(D_c), u0=frozen(u0), c0=frozen(c0),
            G_c=None if G_c is None else frozen(G_c), H_c=None if H_c is None else frozen(H_c),
            x_c_eq=frozen(x_c_eq), u_eq=frozen(u_eq), uc_eq=frozen(uc_eq),
            residuals={k: frozen(v) for k, v in residuals.items()}, links=tuple(drafts),
        )
        return replace(low, links=low._placed_links())

    def signal_rows(self) -> dict[str, Affine]:
        """The signals of the loop as affine maps of X (absolute coordinates) and w:
        name -> (rows, constant, noise matrix) for ``y`` (plant output), ``yhat``
        (controller input), ``uc`` (controller output) and ``u`` (plant input); each
        link maps its source to its destination."""
        sl = self.slices()
        n, n_y = self.n, self.C_p.shape[0]
        Y = np.zeros((n_y, n))
        Y[:, sl["p"]] = self.C_p
        sig: dict[str, Affine] = {"y": (Y, self.y0, np.eye(n_y))}

        def feed(link: LoweredLink) -> None:
            sig[link.role.destination] = _through(sig[link.role.source], link.direct, link.filter[2], link.block)

        feed(self.link_into("yhat"))
        Yhat, yhat0, noise_yhat = sig["yhat"]
        Uc = self.D_c @ Yhat
        Uc[:, sl["c"]] = self.C_c
        sig["uc"] = (Uc, self.D_c @ yhat0 + self.u0, self.D_c @ noise_yhat)
        feed(self.link_into("u"))
        return sig

    def baseline_form(self) -> dict[str, np.ndarray]:
        """The continuous baseline X' = M X + k + B_w w + B_d d + (nonlinear terms), in
        absolute coordinates (every link fed continuously), with ``M``, ``k``, ``B_w``,
        ``B_d``."""
        sl = self.slices()
        P, C = sl["p"], sl["c"]
        n = self.n
        M = np.zeros((n, n))
        k = np.zeros(n)
        B_w = np.zeros((n, self.C_p.shape[0]))
        sig = self.signal_rows()
        U, u_const, u_w = sig["u"]
        M[P, :] = self.B_p @ U
        M[P, P] += self.A_p
        k[P] = self.B_p @ u_const + self.loop.plant.psi0()
        B_w[P] = self.B_p @ u_w
        for lk in self.links:  # each filter fed its source
            A, B, _ = lk.filter
            R, r0, R_w = sig[lk.role.source]
            M[lk.block, :] = B @ R
            M[lk.block, lk.block] += A
            k[lk.block] = B @ r0
            B_w[lk.block] = B @ R_w
        Yhat, yhat0, yhat_w = sig["yhat"]
        M[C, :] = self.B_c @ Yhat
        M[C, C] += self.A_c
        k[C] = self.c0 + self.B_c @ yhat0
        B_w[C] = self.B_c @ yhat_w
        B_d = np.zeros((n, self.F_p.shape[1]))
        B_d[P] = self.F_p
        return dict(M=M, k=k, B_w=B_w, B_d=B_d)

    def _placed_links(self) -> tuple[LoweredLink, ...]:
        """The links with their signals, entries and channels filled in."""
        sig = self.signal_rows()
        x_eq = self.x_eq
        out = []
        row = 0
        for lk in self.links:
            rows, const, noise = sig[lk.role.source]
            entry = np.zeros((self.n, lk.filter[1].shape[1]))
            entry[lk.block] = lk.filter[1]
            raw = np.zeros((self.n, lk.raw_B.shape[1]))
            raw[lk.block] = lk.raw_B
            channels = None
            if lk.spiking:
                channels = slice(row, row + rows.shape[0])
                row += rows.shape[0]
            out.append(replace(lk, channels=channels, rows=frozen(rows), constant=frozen(np.asarray(const, float)),
                               noise=frozen(np.asarray(noise, float)), entry=frozen(entry), raw_entry=frozen(raw),
                               offset=frozen(rows @ x_eq + const)))
        return tuple(out)

    def spike_entry(self) -> np.ndarray:
        """B_e: the columns through which every link's spike error enters X (stacked)."""
        if not self.spiking:
            return np.zeros((self.n, 0))
        return np.hstack([lk.entry for lk in self.spiking])

    def perturbation(self, signal: str) -> np.ndarray:
        """The input matrix of a perturbation v added to ``signal`` (``u``, ``uc`` or
        ``yhat``): X' = ... + B v, through everything that reads it (THEORY 7)."""
        sl = self.slices()
        if signal == "yhat":  # read by the controller, and through D_c by whatever reads u_c
            out = self.perturbation("uc") @ self.D_c
            out[sl["c"]] = self.B_c
            return out
        out = np.zeros((self.n, self.B_p.shape[1]))
        if signal == "u":
            out[sl["p"]] = self.B_p
        else:  # u_c: through the link into the plant input
            a = self.link_into("u")
            out[sl["p"]] = self.B_p @ a.direct
            out[a.block] = a.filter[1]
        return out

    def linear_blocks(self) -> dict[str, np.ndarray]:
        """Linear part of Sigma_cont = (x_p, x_gn, x_fn, x_c) about the equilibrium
        (THEORY sections 2 and 7), with its input matrices.

        Returns ``A`` (closed loop), ``B_d`` (disturbance), ``B_w`` (noise), ``B_e``
        (the spike errors of every spiking link, stacked: X' = ... - B_e e), ``B_v`` (a
        perturbation v added to y_hat at the controller: y_hat = C_f x_fn + v; the
        sensor spike error is v = -y_hat_e and the filtered noise v = C_f x_fw),
        ``B_vu`` (a perturbation added to the plant input u: the spike error of the link into it
        is -u_hat_e), ``C_xp`` (selects x_p).
        """
        form = self.baseline_form()
        sl = self.slices()
        n_p = self.A_p.shape[0]
        C_xp = np.zeros((n_p, self.n))
        C_xp[:, sl["p"]] = np.eye(n_p)
        return dict(A=form["M"], B_d=form["B_d"], B_w=form["B_w"], B_e=self.spike_entry(),
                    B_v=self.perturbation("yhat"), B_vu=self.perturbation("u"), C_xp=C_xp)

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
        plant-input filter -> plant -> controller-input filter
        (:func:`spikecert.linalg.series_pair`)."""
        return series_pair(self.A_p, self.B_p, self.C_p, *self.link_into("u").filter, *self.link_into("yhat").filter)

    def deviation(self, x_p0: np.ndarray, x_f0: np.ndarray, x_c0: np.ndarray,
                  x_g0: np.ndarray | None = None) -> np.ndarray:
        """The full Sigma_cont state's deviation from the target at t = 0 (the plant-input
        filter starts at ``x_g0``, default 0: at rest)."""
        return self.initial_state(x_p0, x_f0, x_c0, x_g0) - self.x_eq
