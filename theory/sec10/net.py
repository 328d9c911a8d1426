"""Independent network model, kernel norms and bounds (THEORY 10 checks).

Not spikecert: plain numpy/scipy.  Kernels K(t) = C exp(A t) B are evaluated through an
eigendecomposition on a fine grid (checked against expm), integrated by a composite
rule with the sign changes located, plus an exponential tail estimate.  Accurate, not
rigorous (the rigorous norms are spikecert's; they are compared where computed).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm, block_diag


@dataclass
class Agent:
    A: np.ndarray            # local state (plant, controller, nominal decoders of in-ports)
    ports: list              # J columns (n,) of each in-port (decoder input, kappa absorbed)
    signals: list            # rows S (n,) of the encoded signals
    Bw: np.ndarray           # noise/disturbance columns (n x m)
    perf: np.ndarray         # performance rows (p x n)
    name: str = ""


@dataclass
class Link:
    src: int                 # agent j
    sig: int                 # signal index of agent j
    dst: int                 # agent k
    port: int                # port index of agent k
    th: tuple = (0.05, 0.05)  # (Delta_1, Delta_2)


@dataclass
class Network:
    agents: list
    links: list
    W: np.ndarray = None     # sup|w| per global noise channel (stacked per agent)
    sins: list = None        # per global noise channel: (a, omega, phase) meaning a cos(omega t + phase) or None

    def __post_init__(self):
        self.off = np.cumsum([0] + [a.A.shape[0] for a in self.agents])
        self.woff = np.cumsum([0] + [a.Bw.shape[1] for a in self.agents])
        self.n = int(self.off[-1])
        self.nw = int(self.woff[-1])

    def glob(self, k, v):
        out = np.zeros(self.n)
        out[self.off[k]:self.off[k + 1]] = v
        return out

    def matrices(self):
        """Global A, E columns (the error e enters as -J), noise columns, perf rows, signal rows per link."""
        A = block_diag(*[a.A for a in self.agents])
        Bw = block_diag(*[a.Bw for a in self.agents]) if self.nw else np.zeros((self.n, 0))
        BE = np.zeros((self.n, len(self.links)))
        S = np.zeros((len(self.links), self.n))
        for i, l in enumerate(self.links):
            J = self.glob(l.dst, self.agents[l.dst].ports[l.port])
            s = self.glob(l.src, self.agents[l.src].signals[l.sig])
            A += np.outer(J, s)
            BE[:, i] = -J
            S[i] = s
        P = np.vstack([np.hstack([np.zeros((a.perf.shape[0], self.off[k])), a.perf,
                                  np.zeros((a.perf.shape[0], self.n - self.off[k + 1]))])
                       for k, a in enumerate(self.agents)])
        return A, BE, Bw, P, S


# ---------------------------------------------------------------- kernel norms

def _modal(A):
    lam, V = np.linalg.eig(A)
    Vi = np.linalg.inv(V)
    return lam, V, Vi


def kernel_grid(A, B, C, T=None, npts=200001, modal=None):
    """K(t) = C exp(A t) B on a uniform grid of [0, T] (shape npts x rows x cols)."""
    lam, V, Vi = modal if modal is not None else _modal(A)
    alpha = -np.max(lam.real)
    assert alpha > 0, "not Hurwitz"
    if T is None:
        T = 40.0 / alpha
    t = np.linspace(0.0, T, npts)
    if np.linalg.cond(V) > 1e6:  # (nearly) defective: step the semigroup instead
        Phi = expm(A * (t[1] - t[0]))
        out = np.empty((npts, C.shape[0], B.shape[1]))
        X = B.astype(float).copy()
        for k in range(npts):
            out[k] = C @ X
            X = Phi @ X
        return t, out
    CV = C @ V
    ViB = Vi @ B
    out = np.empty((npts, C.shape[0], B.shape[1]))
    chunk = max(1, 4_000_000 // max(1, len(lam) * C.shape[0] * B.shape[1]))
    for a in range(0, npts, chunk):
        e = np.exp(np.outer(t[a:a + chunk], lam))  # nt x n
        out[a:a + chunk] = np.einsum("rn,tn,nc->trc", CV, e, ViB).real
    return t, out


def l1(A, B, C, T=None, npts=200001, tv=False):
    """int_0^inf |K_rc(t)| dt (tv=False) or |K(0)| + int |K'| (tv=True), per entry."""
    lam, V, Vi = _modal(A)
    alpha = -np.max(lam.real)
    if T is None:
        T = 40.0 / alpha
    if tv:
        t, K = kernel_grid(A, A @ B, C, T, npts, (lam, V, Vi))
        atom = np.abs(C @ B)
    else:
        t, K = kernel_grid(A, B, C, T, npts, (lam, V, Vi))
        atom = 0.0
    h = t[1] - t[0]
    aK = np.abs(K)
    # trapezoid on |K|; at a sign change the linear interpolant's |.| integral is exact-ish
    s = np.sign(K)
    a0, a1 = K[:-1], K[1:]
    same = s[:-1] * s[1:] >= 0
    trap = 0.5 * h * (np.abs(a0) + np.abs(a1))
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = 0.5 * h * (a0 ** 2 + a1 ** 2) / (np.abs(a0) + np.abs(a1))
    seg = np.where(same, trap, np.nan_to_num(cross))
    val = seg.sum(axis=0)
    tail = aK[-1] / alpha  # crude tail estimate (negligible at T = 40/alpha)
    return val + tail + atom


def peak_gain(A, B, C, **kw):
    return l1(A, B, C, **kw)


def tv(A, B, C, **kw):
    return l1(A, B, C, tv=True, **kw)


# ---------------------------------------------------------------- bounds

def box(th, xi0=(0.0, 0.0)):
    d1, d2 = th
    lo = -xi0[0] - (d2 - xi0[1])
    hi = (d1 - xi0[0]) + xi0[1]
    return lo, hi


def sinusoid_steady(A, Bw, C, sins):
    """Exact steady-state amplitude of C x for x' = A x + Bw w, w_j = a_j cos(om t + ph_j), all at one
    frequency per group: the phasor sum (per row), and the sum of per-channel amplitudes."""
    freqs = sorted({s[1] for s in sins if s is not None})
    exact = np.zeros(C.shape[0])
    per_ch = np.zeros(C.shape[0])
    n = A.shape[0]
    for om in freqs:
        ph = np.zeros(C.shape[0], complex)
        for j, s in enumerate(sins):
            if s is None or s[1] != om:
                continue
            a, _, phi = s
            v = np.linalg.solve(1j * om * np.eye(n) - A, Bw[:, j]) * a * np.exp(1j * phi)
            ph += C @ v
            per_ch += np.abs(C @ v)
        exact += np.abs(ph)
    return exact, per_ch


def monolithic(net: Network, rows=None, npts=100001):
    """E-box route over the stacked links: per row, the TV gains of each link's E (G), the
    limsup spike part (centered box), the noise parts (L1, exact sinusoid)."""
    A, BE, Bw, P, S = net.matrices()
    R = P if rows is None else rows
    G = tv(A, BE, R, npts=npts)                           # rows x links
    half = np.array([(l.th[0] + l.th[1]) / 2 for l in net.links])
    spike = G @ half
    out = dict(A=A, G=G, spike=spike, half=half)
    if net.nw:
        out["noise_l1"] = peak_gain(A, Bw, R, npts=npts) @ net.W
        if net.sins is not None:
            ex, pc = sinusoid_steady(A, Bw, R, net.sins)
            out["noise_sin"], out["noise_sin_perch"] = ex, pc
    return out


def compositional(net: Network, npts=100001):
    """Signals = (agent, signal) pairs used by some link.  Gamma over signals, eta (TV) per (signal, link),
    nu (noise L1) per signal; and the same to each agent's perf rows."""
    sigs = sorted({(l.src, l.sig) for l in net.links})
    idx = {s: i for i, s in enumerate(sigs)}
    ns, nl = len(sigs), len(net.links)
    Gam = np.zeros((ns, ns))
    Eta = np.zeros((ns, nl))
    Nu = np.zeros(ns)
    perf_rows = []
    for k, a in enumerate(net.agents):
        perf_rows += [(k, r) for r in range(a.perf.shape[0])]
    Gp = np.zeros((len(perf_rows), ns))
    Ep = np.zeros((len(perf_rows), nl))
    Np = np.zeros(len(perf_rows))
    cache = {}
    for k, a in enumerate(net.agents):
        out_rows = [(i, a.signals[p]) for (j, p), i in idx.items() if j == k]
        Crows = np.array([r for _, r in out_rows] + list(a.perf)) if out_rows or a.perf.size else None
        inl = [(li, l) for li, l in enumerate(net.links) if l.dst == k]
        if not inl:
            cols = None
        # kernel input columns: one per in-link (via its port, sign: s_s = s - e)
        Jc = np.array([a.ports[l.port] for _, l in inl]).T if inl else np.zeros((a.A.shape[0], 0))
        if inl:
            g = peak_gain(a.A, Jc, Crows, npts=npts)   # |S exp J|_1 per (row, in-link)
            e = tv(a.A, -Jc, Crows, npts=npts)
        nu = peak_gain(a.A, a.Bw, Crows, npts=npts) @ net.W[net.woff[k]:net.woff[k + 1]] if a.Bw.shape[1] else np.zeros(len(Crows))
        no = len(out_rows)
        for ri, (i, _) in enumerate(out_rows):
            Nu[i] = nu[ri]
            for c, (li, l) in enumerate(inl):
                Gam[i, idx[(l.src, l.sig)]] += g[ri, c]   # sum of norms (exact when one link per source signal)
                Eta[i, li] = e[ri, c]
        for rp in range(a.perf.shape[0]):
            pi = perf_rows.index((k, rp))
            Np[pi] = nu[no + rp]
            for c, (li, l) in enumerate(inl):
                Gp[pi, idx[(l.src, l.sig)]] += g[no + rp, c]
                Ep[pi, li] = e[no + rp, c]
    half = np.array([(l.th[0] + l.th[1]) / 2 for l in net.links])
    rho = float(np.max(np.abs(np.linalg.eigvals(Gam)))) if ns else 0.0
    out = dict(sigs=sigs, Gamma=Gam, Eta=Eta, Nu=Nu, Gp=Gp, Ep=Ep, Np=Np, half=half, rho=rho)
    if rho < 1:
        Y = np.linalg.solve(np.eye(ns) - Gam, Eta @ half + Nu)
        out["Y"] = Y
        out["perf"] = Gp @ Y + Ep @ half + Np
        Ys = np.linalg.solve(np.eye(ns) - Gam, Eta @ half)
        out["perf_spike"] = Gp @ Ys + Ep @ half
    return out


def l1_parts(A, B, C, T=None, npts=200001, tv=False):
    """(int K^+, int K^-) per entry (tv=True: of the measure dK = K(0) delta + K' ds)."""
    lam, V, Vi = _modal(A)
    alpha = -np.max(lam.real)
    if T is None:
        T = 40.0 / alpha
    t, K = kernel_grid(A, A @ B if tv else B, C, T, npts, (lam, V, Vi))
    h = t[1] - t[0]
    Kp, Kn = np.maximum(K, 0), np.maximum(-K, 0)
    def integ(F, Fo):
        a0, a1 = F[:-1], F[1:]
        o0, o1 = Fo[:-1], Fo[1:]
        both = (o0 == 0) & (o1 == 0)   # no sign change into the other part
        trap = 0.5 * h * (a0 + a1)
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = 0.5 * h * (a0 + a1) ** 2 / (a0 + a1 + o0 + o1)
        return np.where(both, trap, np.nan_to_num(cross)).sum(axis=0)
    pos, neg = integ(Kp, Kn), integ(Kn, Kp)
    if tv:
        D = C @ B
        pos, neg = pos + np.maximum(D, 0), neg + np.maximum(-D, 0)
    return pos, neg


def box_resp(pos, neg, lo, hi):
    up = pos @ hi + neg @ (-lo)
    down = pos @ (-lo) + neg @ hi
    return np.maximum(up, down)


def free_sup(A, C, X0, T=None, npts=20001):
    """sup_t |C exp(A t) X0| per row (grid; the certificate uses norm bounds above it)."""
    lam, V, Vi = _modal(A)
    alpha = -np.max(lam.real)
    if T is None:
        T = 30.0 / alpha
    t = np.linspace(0, T, npts)
    y = ((C @ V) @ (np.exp(np.outer(lam, t)) * (Vi @ X0)[:, None])).real
    return np.abs(y).max(axis=1)


def comp_alltime(net, c, X0, xi0):
    """Compositional sup bound from t = 0 for one initial state X0 (global) and potentials xi0."""
    sigs = c["sigs"]
    idx = {s: i for i, s in enumerate(sigs)}
    ns = len(sigs)
    theta = np.zeros(ns)
    theta_p = []
    beta = np.zeros(ns)
    beta_p = []
    for k, a in enumerate(net.agents):
        Xk = X0[net.off[k]:net.off[k + 1]]
        out_rows = [(i, a.signals[p]) for (j, p), i in idx.items() if j == k]
        Crows = np.array([r for _, r in out_rows] + list(a.perf))
        th = free_sup(a.A, Crows, Xk)
        inl = [(li, l) for li, l in enumerate(net.links) if l.dst == k]
        if inl:
            Jc = np.array([a.ports[l.port] for _, l in inl]).T
            pos, neg = l1_parts(a.A, -Jc, Crows, tv=True, npts=100001)
            lo = np.array([box(l.th, xi0[li])[0] for li, l in inl])
            hi = np.array([box(l.th, xi0[li])[1] for li, l in inl])
            bx = box_resp(pos, neg, lo, hi)
        else:
            bx = np.zeros(len(Crows))
        no = len(out_rows)
        for ri, (i, _) in enumerate(out_rows):
            theta[i] = th[ri]
            beta[i] = bx[ri]
        theta_p += list(th[no:])
        beta_p += list(bx[no:])
    Y = np.linalg.solve(np.eye(ns) - c["Gamma"], beta + c["Nu"] + theta)
    perf = c["Gp"] @ Y + np.array(beta_p) + c["Np"] + np.array(theta_p)
    return perf, Y


def mono_alltime(net, m, X0, xi0, rows=None):
    A, BE, Bw, P, S = net.matrices()
    R = P if rows is None else rows
    if "parts" not in m:
        m["parts"] = l1_parts(A, BE, R, tv=True, npts=100001)
    pos, neg = m["parts"]
    lo = np.array([box(l.th, xi0[i])[0] for i, l in enumerate(net.links)])
    hi = np.array([box(l.th, xi0[i])[1] for i, l in enumerate(net.links)])
    return free_sup(A, R, X0) + box_resp(pos, neg, lo, hi) + m.get("noise_l1", 0.0)
