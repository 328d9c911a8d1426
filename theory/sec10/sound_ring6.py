import numpy as np, time, sys
from rings import ring
from net import monolithic, compositional, comp_alltime, mono_alltime
from sim import Sim
rng = np.random.default_rng(int(sys.argv[1]) if len(sys.argv) > 1 else 0)
net = ring(6)
N = 6
m = monolithic(net); c = compositional(net)
lim_mono_l1 = m["spike"] + m["noise_l1"]; lim_comp = c["perf"]
print("limsup bounds mono(L1) %.4f comp %.4f mono(sin) %.4f" % (lim_mono_l1.max(), lim_comp.max(), (m["spike"]+m["noise_sin"]).max()))
T, late = 30.0, 15.0
worst = dict(all_m=0, all_c=0, late_m=0, late_c=0)
t0 = time.time()
for trial in range(10):
    X0 = np.zeros(2 * N)
    scale = [0, 0.3, 1.0][trial % 3]
    X0[:] = rng.uniform(-1, 1, 2 * N) * scale
    xi0 = rng.uniform(0, 1, (N, 2)) * 0.05 if trial % 2 else np.zeros((N, 2))
    kind = "sin" if trial == 0 else "bang"
    if kind == "bang":
        sw = []
        for j in range(N):
            if trial % 4 == 1:  # constant +W (the worst for positive kernels)
                sw.append(([0.0], [1.0]))
            else:
                ts = np.sort(rng.uniform(0, T, rng.integers(3, 40)))
                sg = rng.choice([-1.0, 1.0], len(ts) + 1)
                sw.append((np.concatenate([[0.0], ts]), sg))
        s = Sim(net, noise="bang", switch=sw)
    else:
        s = Sim(net, noise="sin")
    r = s.run(X0, T, xi0=xi0, late=late)
    ma = mono_alltime(net, m, X0, xi0); ca, _ = comp_alltime(net, c, X0, xi0)
    rm, rc = (r["peak_all"] / ma).max(), (r["peak_all"] / ca).max()
    limm = (m["spike"] + (m["noise_sin"] if kind == "sin" else m["noise_l1"]))
    lm, lc = (r["peak_late"] / limm).max(), (r["peak_late"] / lim_comp).max()
    worst["all_m"] = max(worst["all_m"], rm); worst["all_c"] = max(worst["all_c"], rc)
    worst["late_m"] = max(worst["late_m"], lm); worst["late_c"] = max(worst["late_c"], lc)
    print(f"trial {trial} {kind} |X0|={np.linalg.norm(X0):.2f} all: sim {r['peak_all'].max():.4f} mono {ma.max():.4f} comp {ca.max():.4f} | late: sim {r['peak_late'].max():.4f} mono {limm.max():.4f} | rates {r['counts'].sum(1).mean()/T:.2f}/s  minISI {r['isi'].min():.3f}")
print("worst ratios sim/bound", {k: round(v, 4) for k, v in worst.items()}, "time", round(time.time()-t0,1))
