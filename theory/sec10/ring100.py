import numpy as np, time
from rings import ring
from net import monolithic, compositional, tv, peak_gain
t0 = time.time()
for N in [6, 20, 100]:
    net = ring(N)
    A, BE, Bw, P, S = net.matrices()
    lam = np.linalg.eigvals(A)
    G = tv(A, BE, P[:1], npts=40001)[0]
    nl1 = peak_gain(A, Bw, P[:1], npts=40001)[0] @ net.W
    from net import sinusoid_steady
    ex, pc = sinusoid_steady(A, Bw, P, net.sins)
    spike = G.sum() * 0.05
    print(f"N={N}: max Re eig {lam.real.max():.4f}; mono spike part {spike:.5f}, +L1 noise {spike+nl1:.5f}, +exact sin max over agents {spike+ex.max():.5f}; G own {G[0]:.4f} upstream1 {G[-1]:.4f}  ({time.time()-t0:.1f}s)", flush=True)
    if N <= 20:
        c = compositional(net, npts=40001)
        print("   comp", c["perf"].max(), "rho", c["rho"])
