"""Sector-bounded agents with a regional constant: ring of 6 with x' = -3.5 x + 1.5 z + c x^3 + w."""
import numpy as np, time
from rings import ring
from net import compositional
N = 6
c = 2.0; R = 0.5; L = c * R * R        # sector |c x^3| <= c R^2 |x| on |x| <= R
net = ring(N, amp=0.3)
cc = compositional(net, npts=60001)
gam, eta, nu = 3/7, cc["Eta"].max(), cc["Nu"].max()
selfgain = L / 3.5                      # |q -> x|_1 L : kernel e^{-3.5 t} (the sector argument is x itself)
rho = gam + selfgain
Y = (eta * 0.05 + nu) / (1 - rho)
print(f"Gamma_ext rho = {rho:.4f}; Y = {Y:.4f}; region R = {R}: margin {(R - Y)/R:.3f}")
for c3 in [3.0]:
    f = lambda r: r * (4/7 - c3 * r * r / 3.5)
    rs = np.linspace(0.01, 1, 1000); print(f"c = {c3}: max_R R(1 - rho(R)) = {f(rs).max():.4f} < needed {eta*0.05+nu:.4f}: no certificate")

def sim(X0, T, h, c, noise_fn, th=0.05):
    A = np.array([[-3.5, 1.5], [0, -20.0]])
    x = X0[0::2].copy(); z = X0[1::2].copy()
    xi = np.zeros((N, 2)); peak = 0.0; t = 0.0; counts = np.zeros((N, 2), int)
    def f(x, z, t):
        return -3.5 * x + 1.5 * z + c * x ** 3 + noise_fn(t), -20.0 * z
    nsteps = int(round(T / h))
    for k in range(nsteps):
        k1 = f(x, z, t); k2 = f(x + h/2*k1[0], z + h/2*k1[1], t + h/2)
        k3 = f(x + h/2*k2[0], z + h/2*k2[1], t + h/2); k4 = f(x + h*k3[0], z + h*k3[1], t + h)
        xn = x + h/6*(k1[0] + 2*k2[0] + 2*k3[0] + k4[0]); zn = z + h/6*(k1[1] + 2*k2[1] + 2*k3[1] + k4[1])
        # potentials: trapezoid of max(0, +-s) with the sign change located linearly
        s0, s1 = x, xn
        pos = np.where((s0 >= 0) & (s1 >= 0), 0.5*h*(s0 + s1), np.where((s0 <= 0) & (s1 <= 0), 0.0,
                       0.5*h*np.maximum(s0, s1)**2 / (np.abs(s0) + np.abs(s1) + 1e-300)))
        neg = np.where((s0 <= 0) & (s1 <= 0), -0.5*h*(s0 + s1), np.where((s0 >= 0) & (s1 >= 0), 0.0,
                       0.5*h*np.maximum(-s0, -s1)**2 / (np.abs(s0) + np.abs(s1) + 1e-300)))
        xi[:, 0] += pos; xi[:, 1] += neg
        x, z, t = xn, zn, t + h
        for l, sg in ((0, 1.0), (1, -1.0)):
            fire = xi[:, l] >= th
            if fire.any():
                xi[fire, l] -= th
                counts[fire, l] += 1
                idx = np.nonzero(fire)[0]
                z[(idx + 1) % N] += sg * 20.0 * th      # link k -> k+1: the receiver's decoder jumps
        peak = max(peak, np.abs(x).max())
        if not np.isfinite(peak) or peak > 50:
            return peak, t, counts
    return peak, t, counts
t0 = time.time()
rng = np.random.default_rng(4)
for trial in range(4):
    if trial == 0:
        nf = lambda t: 0.3 * np.ones(N)
    elif trial == 1:
        nf = lambda t: 0.3 * np.sin(2 * t + np.arange(N))
    else:
        sw = np.sort(rng.uniform(0, 20, 30)); sg = rng.choice([-1.0, 1.0], (31, N))
        nf = lambda t, sw=sw, sg=sg: 0.3 * sg[np.searchsorted(sw, t)]
    peak, T, cnt = sim(np.zeros(2 * N), 20.0, 2e-4, c, nf)
    print(f"trial {trial}: sup|x| = {peak:.4f} <= Y = {Y:.4f} (region {R}); spikes/s/link {cnt.sum()/20/N:.2f}  ({time.time()-t0:.0f}s)", flush=True)
X0 = np.full(2 * N, 1.05)
peak, T, _ = sim(X0, 5.0, 2e-4, c, lambda t: 0.0 * np.ones(N))
print(f"outside the certified initial set (x_k(0) = z_k(0) = 1.05, beyond the unstable synchronous equilibrium x = 1): |x| reaches {peak:.1f} at t = {T:.2f}")
