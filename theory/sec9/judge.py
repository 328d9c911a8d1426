"""Independent event-driven judge simulator for THEORY 9 checks (not spikecert code).

Exact between events: the smooth state, sinusoidal inputs (as oscillator states), the
constant 1, and every potential / modulator integrator form one linear system
Z' = M(mode) Z, advanced with expm.  Events: sign changes of encoded signals,
threshold crossings, refractory ends, arrivals (delay / jitter), Sigma-Delta switches.
Roots are bracketed on a sub-grid and located with brentq on expm-evaluated values.
"""
from __future__ import annotations

import os
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import heapq
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq


@dataclass
class Link:
    S: np.ndarray            # encoded s = S X + s0 + noise
    s0: np.ndarray
    J: np.ndarray            # n x nch: decoder input column (jump per unit amplitude / input for SD)
    th: np.ndarray           # nch x 2 thresholds (IaF) ; for SD unused
    noise: list = field(default_factory=list)   # (channel, a, omega, phase): a cos(omega t + phase)
    model: str = "iaf"       # "iaf" or "sd"
    refractory: float = 0.0
    mode: str = "none"       # "clamp" | "postpone"
    leak: float = 0.0
    xi0: np.ndarray | None = None
    # channel
    delay: float = 0.0
    jitter: object = None    # None or function(link_idx, ch, l, t_emit, k) -> j in [0, J]
    drop: object = None      # None or function(ch, l, t_emit, k) -> bool
    # sigma-delta
    b: float = 1.0
    delta: float = 0.05
    kappa: float = 1.0
    q0: np.ndarray | None = None
    z0: np.ndarray | None = None


class Sim:
    def __init__(self, A, links, dist=(), const=None, n_p=1, hsub=2e-3):
        """A: n x n; dist: list of (column vector B (n,), a, omega, phase) = B a cos(omega t + phase);
        const: constant input vector (n,) or None."""
        self.A = np.asarray(A, float)
        self.n = self.A.shape[0]
        self.links = links
        self.dist = list(dist)
        self.const = np.zeros(self.n) if const is None else np.asarray(const, float)
        self.n_p = n_p
        self.hsub = hsub
        # oscillators: one per sinusoid (dist and noise)
        sins = [(om, ph) for (_, a, om, ph) in self.dist]
        for lk in links:
            sins += [(om, ph) for (_, a, om, ph) in lk.noise]
        self.sins = sins
        self.n_osc = 2 * len(sins)
        self.i_one = self.n + self.n_osc
        # potentials: per link per channel 2 (iaf) or 1 (sd: q)
        self.pot_off = []
        k = self.i_one + 1
        for lk in links:
            nch = lk.S.shape[0]
            self.pot_off.append(k)
            k += 2 * nch if lk.model == "iaf" else nch
        self.N = k
        self._cache = {}
        self._ecache = {}
        self._fcache = {}

    # ---- rows --------------------------------------------------------------------
    def s_row(self, li, c):
        lk = self.links[li]
        r = np.zeros(self.N)
        r[:self.n] = lk.S[c]
        r[self.i_one] = lk.s0[c]
        base = len(self.dist) + sum(len(l.noise) for l in self.links[:li])
        for j, (ch, a, om, ph) in enumerate(lk.noise):
            if ch == c:
                r[self.n + 2 * (base + j)] += a  # cos state
        return r

    def build(self, mode):
        """mode: tuple per link per channel of (sign, charging flags or z)."""
        key = mode
        if key in self._cache:
            return self._cache[key]
        N, n = self.N, self.n
        M = np.zeros((N, N))
        M[:n, :n] = self.A
        M[:n, self.i_one] = self.const
        for j, (B, a, om, ph) in enumerate(self.dist):
            M[:n, n + 2 * j] += np.asarray(B, float) * a
        for j, (om, ph) in enumerate(self.sins):
            ic, is_ = n + 2 * j, n + 2 * j + 1  # c = cos(om t + ph), s = sin: c' = -om s, s' = om c
            M[ic, is_] = -om
            M[is_, ic] = om
        for li, lk in enumerate(self.links):
            off = self.pot_off[li]
            for c in range(lk.S.shape[0]):
                row = self.s_row(li, c)
                m = mode[li][c]
                if lk.model == "iaf":
                    sign, ch1, ch2 = m
                    i1, i2 = off + 2 * c, off + 2 * c + 1
                    if sign > 0 and ch1:
                        M[i1] += row
                    if sign < 0 and ch2:
                        M[i2] -= row
                    if lk.leak:
                        M[i1, i1] -= lk.leak
                        M[i2, i2] -= lk.leak
                else:
                    z, zr = m
                    iq = off + c
                    M[iq] += row / lk.kappa
                    M[iq, self.i_one] -= lk.b * z / lk.kappa
                    M[:n, self.i_one] += lk.J[:, c] * lk.b * zr
        self._cache[key] = M
        return M

    # ---- run ---------------------------------------------------------------------
    def run(self, X0, T, window=None, record_s=True, max_events=2_000_000):
        n, N = self.n, self.N
        Z = np.zeros(N)
        Z[:n] = X0
        for j, (om, ph) in enumerate(self.sins):
            Z[n + 2 * j] = math.cos(ph)
            Z[n + 2 * j + 1] = math.sin(ph)
        Z[self.i_one] = 1.0
        links = self.links
        rows = [[self.s_row(li, c) for c in range(lk.S.shape[0])] for li, lk in enumerate(links)]
        refr_end = []   # per link per channel per neuron
        counts = []
        last = []
        isi = []
        kidx = []
        for li, lk in enumerate(links):
            nch = lk.S.shape[0]
            off = self.pot_off[li]
            if lk.model == "iaf":
                xi0 = np.zeros((nch, 2)) if lk.xi0 is None else np.asarray(lk.xi0, float)
                for c in range(nch):
                    Z[off + 2 * c] = xi0[c, 0]
                    Z[off + 2 * c + 1] = xi0[c, 1]
            else:
                q0 = np.zeros(nch) if lk.q0 is None else np.asarray(lk.q0, float)
                Z[off:off + nch] = q0
            refr_end.append(np.full((nch, 2), -np.inf))
            counts.append(np.zeros((nch, 2), int))
            last.append(np.full((nch, 2), -np.inf))
            isi.append(np.full((nch, 2), np.inf))
            kidx.append(np.zeros((nch, 2), int))
        zs = []
        for li, lk in enumerate(links):
            if lk.model == "sd":
                zs.append(np.ones(lk.S.shape[0]) if lk.z0 is None else np.array(lk.z0, float))
            else:
                zs.append(None)
        zrs = [None if z is None else z.copy() for z in zs]
        sdlevel = {}
        heap = []  # (t_arrival, seq, li, c, amp)
        seq = 0
        out = dict(xmax_all=0.0, xmax_win=0.0, smax=[np.zeros(lk.S.shape[0]) for lk in links],
                   sdev=[np.zeros(lk.S.shape[0]) for lk in links], switches=[0] * len(links),
                   sw_min=[np.inf] * len(links), escaped=False, traj=[])
        sw_last = [np.full(lk.S.shape[0], -np.inf) for lk in links]

        def observe(t, Z):
            xn = float(np.linalg.norm(Z[:self.n_p]))
            if xn > out["xmax_all"]:
                out["xmax_all"] = xn
            if window is not None and window[0] <= t <= window[1] and xn > out["xmax_win"]:
                out["xmax_win"] = xn
            if record_s:
                for li, lk in enumerate(links):
                    for c in range(lk.S.shape[0]):
                        v = rows[li][c] @ Z
                        if abs(v) > out["smax"][li][c]:
                            out["smax"][li][c] = abs(v)
                        dv = abs(v - lk.s0[c])
                        if dv > out["sdev"][li][c]:
                            out["sdev"][li][c] = dv
            return xn

        def current_mode(t, Z, probe=None):
            mode = []
            for li, lk in enumerate(links):
                mm = []
                for c in range(lk.S.shape[0]):
                    if lk.model == "sd":
                        mm.append((float(zs[li][c]), float(zrs[li][c])))
                        continue
                    v = rows[li][c] @ Z if probe is None else probe(li, c)
                    sign = 1 if v > 0 else (-1 if v < 0 else 0)
                    ch1 = not (lk.mode == "clamp" and t < refr_end[li][c, 0])
                    ch2 = not (lk.mode == "clamp" and t < refr_end[li][c, 1])
                    mm.append((sign, ch1, ch2))
                mode.append(tuple(mm))
            return tuple(mode)

        def fire(t, li, c, l):
            lk = links[li]
            off = self.pot_off[li]
            i = off + 2 * c + l
            Z[i] = max(Z[i] - lk.th[c, l], 0.0)
            if lk.refractory > 0:
                refr_end[li][c, l] = t + lk.refractory
            k = counts[li][c, l]
            if k > 0:
                isi[li][c, l] = min(isi[li][c, l], t - last[li][c, l])
            last[li][c, l] = t
            counts[li][c, l] = k + 1
            amp = lk.th[c, l] * (1 if l == 0 else -1)
            if lk.drop is not None and lk.drop(c, l, t, k):
                return
            j = 0.0 if lk.jitter is None else lk.jitter(li, c, l, t, k)
            ta = t + lk.delay + j
            nonlocal seq
            if ta <= t:
                Z[:self.n] += lk.J[:, c] * amp
            else:
                heapq.heappush(heap, (ta, seq, li, c, amp))
                seq += 1

        # firing at t = 0 of potentials at threshold
        t = 0.0
        for li, lk in enumerate(links):
            if lk.model == "iaf":
                off = self.pot_off[li]
                for c in range(lk.S.shape[0]):
                    for l in range(2):
                        if Z[off + 2 * c + l] >= lk.th[c, l]:
                            fire(0.0, li, c, l)
        observe(0.0, Z)
        mode = current_mode(0.0, Z)
        hs = self.hsub
        nev = 0
        while t < T and nev < max_events:
            if not np.isfinite(Z).all() or np.linalg.norm(Z[:self.n]) > 1e6:
                out["escaped"] = True
                break
            M = self.build(mode)
            # timed events
            t_timed = T
            if heap:
                t_timed = min(t_timed, heap[0][0])
            for li, lk in enumerate(links):
                if lk.refractory > 0:
                    re = refr_end[li][refr_end[li] > t]
                    if re.size:
                        t_timed = min(t_timed, float(re.min()))
            H = min(hs, t_timed - t)
            if H <= 0:
                H = 0.0
            # event functions, positive before the event
            rkey = tuple(bool(t < x) for li in range(len(links)) for x in refr_end[li].ravel()) + tuple(
                float(v) for z in zs if z is not None for v in z) + tuple(float(v) for z in zrs if z is not None for v in z)
            fkey = (mode, rkey)
            funcs = self._fcache.get(fkey)
            if funcs is None:
                funcs = self._fcache[fkey] = self._funcs(mode, t, refr_end, zs, rows)
            if H == hs:
                E = self._ecache.get(mode)
                if E is None:
                    E = self._ecache[mode] = expm(M * hs)
            else:
                E = expm(M * H) if H > 0 else np.eye(self.N)
            Z1 = E @ Z
            t_ev, which = None, []
            if H > 0:
                for f in funcs:
                    r = f[-1]
                    f0, f1 = r @ Z, r @ Z1
                    if f1 <= 0 < f0 or (f1 <= 0 and f0 <= 0 and f[0] != "sign"):
                        if f0 <= 0:
                            tau = 0.0
                        else:
                            tau = _root(M, Z, r, H, f0, f1)
                        if t_ev is None or tau < t_ev - 1e-14:
                            t_ev, which = tau, [f]
                        elif abs(tau - t_ev) <= 1e-14:
                            which.append(f)
            if t_ev is None:
                Z = Z1
                t = t_timed if H == t_timed - t else t + H
                observe(t, Z)
                # timed events at t
                while heap and heap[0][0] <= t + 1e-15:
                    ta, sq, li, c, amp = heapq.heappop(heap)
                    if amp != amp:
                        zrs[li][c] = sdlevel.pop(sq)
                    else:
                        Z[:self.n] += links[li].J[:, c] * amp
                    nev += 1
                for li, lk in enumerate(links):
                    if lk.refractory > 0 and lk.mode == "postpone":
                        off = self.pot_off[li]
                        for c in range(lk.S.shape[0]):
                            for l in range(2):
                                if abs(refr_end[li][c, l] - t) <= 1e-12 and Z[off + 2 * c + l] >= lk.th[c, l]:
                                    out["postponed"] = out.get("postponed", 0) + 1
                                    out["xi_max"] = max(out.get("xi_max", 0.0), Z[off + 2 * c + l])
                                    fire(t, li, c, l)
                                    nev += 1
                observe(t, Z)
                mode = current_mode(t, Z)
                # a sign that is 0: probe the derivative
                mode = self._fix_zero(mode, M, Z, rows, t, current_mode)
                continue
            Z = expm(M * t_ev) @ Z if t_ev > 0 else Z
            t = t + t_ev
            observe(t, Z)
            nev += 1
            for f in which:
                if f[0] == "thr":
                    _, li, c, l, _ = f
                    fire(t, li, c, l)
                elif f[0] == "sd":
                    _, li, c, _ = f
                    lk = links[li]
                    zs[li][c] = -zs[li][c]
                    jj = 0.0 if lk.jitter is None else lk.jitter(li, c, 0 if zs[li][c] > 0 else 1, t, out["switches"][li])
                    if lk.delay + jj <= 0:
                        zrs[li][c] = zs[li][c]
                    else:
                        heapq.heappush(heap, (t + lk.delay + jj, seq, li, c, float("nan")))
                        sdlevel[seq] = zs[li][c]
                        seq += 1
                    out["switches"][li] += 1
                    if sw_last[li][c] > -np.inf:
                        out["sw_min"][li] = min(out["sw_min"][li], t - sw_last[li][c])
                    sw_last[li][c] = t
            observe(t, Z)
            # new mode: probe signs just after t with the current mode's flow
            M_old = M
            Zp = expm(M_old * 1e-9) @ Z
            mode = current_mode(t, Z, probe=lambda li, c: rows[li][c] @ Zp)
        out["t_end"] = t
        out["counts"] = counts
        out["isi"] = isi
        out["Z"] = Z
        return out

    def _funcs(self, mode, t, refr_end, zs, rows):
        links = self.links
        funcs = []
        for li, lk in enumerate(links):
            off = self.pot_off[li]
            for c in range(lk.S.shape[0]):
                if lk.model == "sd":
                    r = np.zeros(self.N)
                    r[off + c] = zs[li][c]
                    r[self.i_one] = lk.delta
                    funcs.append(("sd", li, c, r))
                    continue
                sign = mode[li][c][0]
                if sign != 0:
                    funcs.append(("sign", li, c, sign * rows[li][c]))
                for l in range(2):
                    if lk.mode in ("clamp", "postpone") and t < refr_end[li][c, l]:
                        continue
                    if (l == 0 and sign > 0) or (l == 1 and sign < 0) or sign == 0:
                        r = np.zeros(self.N)
                        r[self.i_one] = lk.th[c, l]
                        r[off + 2 * c + l] = -1.0
                        funcs.append(("thr", li, c, l, r))
        return funcs

    def _fix_zero(self, mode, M, Z, rows, t, current_mode):
        need = any(m[0] == 0 for lm in mode for m in lm if isinstance(m, tuple))
        if not need:
            return mode
        Zp = expm(M * 1e-9) @ Z
        return current_mode(t, Z, probe=lambda li, c: rows[li][c] @ Zp)


# ---- kernels (fine-grid evaluation; checks only) ------------------------------------
def kernel(A, r, b, T=None, h=1e-4):
    """K(u) = r exp(A u) b on a grid [0, T]."""
    A = np.asarray(A, float)
    alpha = -max(np.linalg.eigvals(A).real)
    if T is None:
        T = 40.0 / alpha
    n = int(math.ceil(T / h))
    E = expm(A * h)
    x = np.asarray(b, float).copy()
    out = np.empty(n + 1)
    for k in range(n + 1):
        out[k] = r @ x
        x = E @ x
    return np.arange(n + 1) * h, out


def l1(f, h):
    # trapezoid on |f| with a tiny safety factor (fine grid, smooth kernels)
    a = np.abs(f)
    return float(h * (a.sum() - 0.5 * (a[0] + a[-1]))) * (1 + 1e-6)


def _root(M, Z, r, H, f0, f1):
    """tau in (0, H] with r exp(M tau) Z = 0, f0 > 0 >= f1: safeguarded Newton."""
    lo, hi, flo, fhi = 0.0, H, f0, f1
    tau = H * f0 / (f0 - f1)
    for _ in range(60):
        Et = expm(M * tau)
        Zt = Et @ Z
        g = r @ Zt
        if g > 0:
            lo, flo = tau, g
        else:
            hi, fhi = tau, g
        if hi - lo <= 1e-15 * max(1.0, hi) or g == 0:
            break
        d = r @ (M @ Zt)
        nxt = tau - g / d if d != 0 else 0.5 * (lo + hi)
        if not (lo < nxt < hi):
            nxt = lo + (hi - lo) * flo / (flo - fhi) if flo != fhi else 0.5 * (lo + hi)
            if not (lo < nxt < hi):
                nxt = 0.5 * (lo + hi)
        if abs(nxt - tau) <= 1e-16 * max(1.0, tau) + 1e-18:
            tau = nxt
            break
        tau = nxt
    # return a point at or after the root (the function <= 0 there), within rounding
    return hi if (r @ (expm(M * tau) @ Z)) > 0 else tau
