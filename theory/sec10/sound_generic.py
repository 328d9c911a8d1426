import numpy as np, time
from net import monolithic, compositional, comp_alltime, mono_alltime
from sim import Sim

def soundness(net, trials, rng, T=30.0, late=15.0, x0scale=(0, 0.5, 2.0), label="", h=2e-3, quiet=False):
    m = monolithic(net, npts=40001); c = compositional(net, npts=40001)
    limm = m["spike"] + m["noise_l1"]; limc = c.get("perf")
    N = len(net.agents)
    worst = dict(all_m=0, all_c=0, late_m=0, late_c=0, dwell=0)
    for trial in range(trials):
        X0 = rng.uniform(-1, 1, net.n) * x0scale[trial % len(x0scale)]
        xi0 = np.array([rng.uniform(0, 1, 2) * np.array(l.th) for l in net.links]) if trial % 2 else np.zeros((len(net.links), 2))
        sw = []
        for j in range(net.nw):
            if trial % 3 == 1:
                sw.append(([0.0], [rng.choice([-1.0, 1.0])]))
            else:
                ts = np.sort(rng.uniform(0, T, rng.integers(3, 30)))
                sw.append((np.concatenate([[0.0], ts]), rng.choice([-1.0, 1.0], len(ts) + 1)))
        s = Sim(net, noise="bang", switch=sw, h=h)
        r = s.run(X0, T, xi0=xi0, late=late)
        ma = mono_alltime(net, m, X0, xi0)
        worst["all_m"] = max(worst["all_m"], (r["peak_all"] / ma).max())
        worst["late_m"] = max(worst["late_m"], (r["peak_late"] / limm).max())
        if limc is not None:
            ca, Y = comp_alltime(net, c, X0, xi0)
            worst["all_c"] = max(worst["all_c"], (r["peak_all"] / ca).max())
            worst["late_c"] = max(worst["late_c"], (r["peak_late"] / limc).max())
            # dwell from t=0: Delta / Y of the link's signal
            sigs = c["sigs"]; idx = {s_: i for i, s_ in enumerate(sigs)}
            dw = np.array([min(l.th) / Y[idx[(l.src, l.sig)]] for l in net.links])
            worst["dwell"] = max(worst["dwell"], (dw / r["isi"].min(axis=1)).max())
        if not quiet:
            print(f"  {label} trial {trial}: all sim {r['peak_all'].max():.4f} mono {ma.max():.4f}"
                  + (f" comp {ca.max():.4f}" if limc is not None else "") + f" | late sim {r['peak_late'].max():.4f} mono {limm.max():.4f}"
                  + (f" comp {limc.max():.4f}" if limc is not None else "") + f" | spikes/s/link {r['counts'].sum()/T/len(net.links):.2f}", flush=True)
    return worst
