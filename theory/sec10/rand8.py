import numpy as np, sys, time
from nbhd import random_net, nbhd_bound
from net import compositional, monolithic
t0=time.time()
rows=[]
for seed in range(int(sys.argv[1]), int(sys.argv[2])):
    osc = len(sys.argv) > 3
    net, kappa = random_net(seed, osc=osc)
    c = compositional(net, npts=40001); m = monolithic(net, npts=40001)
    A = m["A"]; ev = max(np.linalg.eigvals(A).real)
    mono = m["spike"] + m["noise_l1"]; comp = c["perf"]
    rho2, nb2 = nbhd_bound(net, 1, npts=40001)
    rows.append((seed, c["rho"], mono.max(), comp.max(), nb2.max(), np.median(comp/mono), (comp/mono).max(), np.median(nb2/mono)))
    print(f"seed {seed}: rho {c['rho']:.3f} (1-hop nbhd {rho2:.3f}) maxRe {ev:.3f} | max bound mono {mono.max():.4f} comp {comp.max():.4f} nbhd1 {nb2.max():.4f} | comp/mono per agent median {np.median(comp/mono):.2f} max {(comp/mono).max():.2f} min {(comp/mono).min():.2f}; nbhd1/mono median {np.median(nb2/mono):.2f}", flush=True)
r = np.array(rows)
print("ratio of max bounds comp/mono: median %.2f range %.2f-%.2f; nbhd1/mono median %.2f" % (np.median(r[:,3]/r[:,2]), (r[:,3]/r[:,2]).min(), (r[:,3]/r[:,2]).max(), np.median(r[:,4]/r[:,2])), time.time()-t0)
