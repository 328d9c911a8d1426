import numpy as np
from scipy.linalg import expm
from rings import ring
from net import compositional, peak_gain, tv, l1_parts, box_resp, box
from sim import Sim
net = ring(6); N = 6
a = net.agents[0]
def weighted(lam):
    Al = a.A + lam*np.eye(2)
    g = peak_gain(Al, a.ports[0][:,None], a.signals[0][None,:], npts=80001)[0,0]
    return g
for lam in [0.0, 0.5, 1.0, 1.5, 1.8, 1.84, 1.846, 1.85]:
    try:
        print("lambda %.3f  Gamma_lambda %.5f" % (lam, weighted(lam)))
    except AssertionError as e:
        print(lam, e)
# exact: Gamma_lambda = 30/((3.5-l)(20-l)) = 1 at l = 1.8473
print("root", (23.5 - np.sqrt(23.5**2 - 4*40))/2)
c = compositional(net, npts=60001)
rng = np.random.default_rng(3)
worst = 0; worst_sup = 0
for trial in range(4):
    X0 = rng.uniform(-2, 2, 12)
    sw = [([0.0] + list(np.sort(rng.uniform(0, 15, 10))), list(rng.choice([-1.0, 1.0], 11))) for _ in range(N)]
    s = Sim(net, noise="bang", switch=sw, h=2e-3)
    r = s.run(X0, 15.0, late=0.0, rec_every=1)
    ts = np.array([t for t, _ in r["trace"]]); X = np.abs(np.array([x for _, x in r["trace"]]))
    # forced part bound b (theta = 0), all-time boxes (xi0 = 0 -> [-Delta, Delta]): spike TV*Delta + noise L1
    b = c["Gp"] @ np.linalg.solve(np.eye(N) - c["Gamma"], c["Eta"] @ c["half"] + c["Nu"]) + c["Ep"] @ c["half"] + c["Np"]
    env = np.full_like(X, np.inf)
    for lam in [0.0, 0.5, 1.0, 1.5, 1.8]:
        Al = a.A + lam*np.eye(2)
        gl = weighted(lam)
        # theta_lambda per agent: sup_t e^{lam t}|x-component of exp(A t) X_k(0)| on a grid
        tt = np.linspace(0, 20, 4001)
        th = np.array([max(abs((expm(Al*t) @ X0[2*k:2*k+2])[0]) for t in tt[::10]) for k in range(N)])
        Gl = gl * np.roll(np.eye(N), 1, axis=0)   # x_k driven by x_{k-1}
        Yl = np.linalg.solve(np.eye(N) - Gl, th)   # sup e^{lam t}|x_k^0|
        env = np.minimum(env, b[None, :] + np.exp(-lam*ts)[:, None]*Yl[None, :])
    ratio = (X / env).max()
    worst = max(worst, ratio)
    print("trial", trial, "|X0|=%.2f max |x|/envelope = %.4f" % (np.linalg.norm(X0), ratio), " at t=%.2f" % ts[np.unravel_index((X/env).argmax(), X.shape)[0]])
print("worst", worst)
