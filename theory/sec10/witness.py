import numpy as np, sys, time
from nbhd import random_net
from net import monolithic, kernel_grid
from sim import Sim
t0 = time.time()
for seed in [int(s) for s in sys.argv[1:]]:
    net, _ = random_net(seed)
    m = monolithic(net, npts=40001)
    A, BE, Bw, P, S = net.matrices()
    lim = m["spike"] + m["noise_l1"]
    r = int(np.argmax(lim)); T = 20.0
    t, K = kernel_grid(A, Bw, P[r:r+1], T=T, npts=20001)   # h_rj(u), u in [0, T]
    sw = []
    for j in range(net.nw):
        sg = np.sign(K[:, 0, j])[::-1]          # w_j(t) = W sign(h_rj(T - t)), t = T - u
        tt = (T - t)[::-1]
        ch = np.nonzero(np.diff(sg) != 0)[0]
        times = [0.0] + list(tt[ch + 1]); signs = [sg[0] if sg[0] != 0 else 1.0] + list(sg[ch + 1])
        signs = [s_ if s_ != 0 else 1.0 for s_ in signs]
        sw.append((times, signs))
    best = 0
    for trial in range(3):
        xi0 = np.zeros((len(net.links), 2)) if trial == 0 else np.random.default_rng(trial).uniform(0, 1, (len(net.links), 2)) * 0.05
        s = Sim(net, noise="bang", switch=sw)
        res = s.run(np.zeros(net.n), T, xi0=xi0, late=T - 1.0, rec_every=1)
        xr = abs(res["trace"][-1][1][r])
        best = max(best, xr)
    print(f"seed {seed}: agent {r}: |x_r(T)| with the kernel-sign witness {best:.4f}; noise part {m['noise_l1'][r]:.4f}, bound {lim[r]:.4f}: ratio {best/lim[r]:.3f}  ({time.time()-t0:.0f}s)", flush=True)
