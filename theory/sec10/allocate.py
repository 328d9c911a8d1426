import numpy as np, time, copy
from scipy.optimize import minimize
from nbhd import random_net
from net import monolithic, compositional
from sim import Sim
t0 = time.time()
net, _ = random_net(0)
L = len(net.links)
m = monolithic(net, npts=40001)
G = m["G"]; n_r = m["noise_l1"]          # rows = agents' perf, cols = links (TV gains)
U = 0.35
# signal mass: mean |s_l| in a continuous-baseline run with the bounded noise as random bang-bang (same seed as below)
rng = np.random.default_rng(11)
T = 40.0
sw = [([0.0] + list(np.sort(rng.uniform(0, T, 25))), list(rng.choice([-1.0, 1.0], 26))) for _ in range(net.nw)]
def run(th):
    n2 = copy.deepcopy(net)
    for l, d in zip(n2.links, th):
        l.th = (d, d)
    s = Sim(n2, noise="bang", switch=sw)
    return s.run(np.zeros(net.n), T, late=10.0)
# baseline mass from a fine-threshold run (approximates the continuous loop)
r0 = run(np.full(L, 0.005))
mass = r0["counts"].sum(1) * 0.005 / T      # spikes * Delta / T ~ mean |s|
uni = (U - n_r.max()) / G.sum(1).max()
d_uni = np.full(L, uni)
print("links", L, "uniform Delta meeting U=%.2f: %.4f (bound %.4f)" % (U, uni, (G @ d_uni + n_r).max()))
# convex program in u = log Delta
obj = lambda u: float(np.sum(mass * np.exp(-u)))
jac = lambda u: -mass * np.exp(-u)
cons = [{"type": "ineq", "fun": lambda u, r=r: (U - n_r[r]) - G[r] @ np.exp(u), "jac": lambda u, r=r: -G[r] * np.exp(u)} for r in range(G.shape[0])]
res = minimize(obj, np.log(d_uni), jac=jac, constraints=cons, method="SLSQP", bounds=[(np.log(1e-4), np.log(1.0))]*L, options=dict(ftol=1e-12, maxiter=500))
d_opt = np.exp(res.x) * (1 - 1e-9)
print("optimised: success", res.success, "bound max %.4f, Delta range %.4f-%.4f" % ((G @ d_opt + n_r).max(), d_opt.min(), d_opt.max()))
print("predicted total rate: uniform %.1f/s, optimised %.1f/s" % (np.sum(mass / d_uni), np.sum(mass / d_opt)))
for name, d in [("uniform", d_uni), ("optimised", d_opt)]:
    r = run(d)
    print("  %s: measured spikes/s total %.1f, late max |x| %.4f (bound %.4f, target %.2f)" % (name, r["counts"].sum()/T, r["peak_late"].max(), (G @ d + n_r).max(), U), round(time.time()-t0, 1), flush=True)
# per-link share of the binding row under the optimum
rb = int(np.argmax(G @ d_opt + n_r)); sh = G[rb] * d_opt / (G[rb] @ d_opt)
print("binding agent", rb, "link shares", np.round(sh, 3))
