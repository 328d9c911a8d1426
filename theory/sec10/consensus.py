import numpy as np, time
from fractions import Fraction
from scipy.linalg import null_space
from net import Agent, Link, Network, tv, peak_gain, monolithic, compositional, sinusoid_steady
from rings import ring
from sim import Sim
t0 = time.time()
# (i) the leaky ring (Hurwitz): disagreement rows directly
N = 6
net = ring(N)
A, BE, Bw, P, S = net.matrices()
Pi = np.eye(N) - np.ones((N, N)) / N
Rd = Pi @ P
Gd = tv(A, BE, Rd, npts=60001); nd = peak_gain(A, Bw, Rd, npts=60001) @ net.W
exd, _ = sinusoid_steady(A, Bw, Rd, net.sins)
c = compositional(net, npts=60001)
X = c["perf"]; comp_dis = (1 - 1/N) * X + (X.sum() - X) / N
print("leaky ring: disagreement mono spike %.4f +L1 %.4f +sin %.4f | comp (triangle) %.4f" % (
    (Gd@c['half']).max(), (Gd@c['half'] + nd).max(), (Gd@c['half'] + exd).max(), comp_dis.max()))
s = Sim(net, noise="sin"); r = s.run(np.zeros(2*N), 200.0, late=50.0, rec_every=5)
ts = np.array([t for t,_ in r["trace"]]); Xs = np.array([x for _,x in r["trace"]])
D = Xs - Xs.mean(axis=1, keepdims=True)
print("  sim late max |x_k - mean| = %.4f (|x_k| %.4f)" % (np.abs(D[ts >= 50]).max(), np.abs(Xs[ts >= 50]).max()))

# (ii) neutral consensus on a bidirectional ring
def cring(N, kap=2.0, af=20.0, amp=0.3, om=2.0, th=(0.05, 0.05), const=None):
    agents = []
    for k in range(N):
        A = np.array([[-kap, kap/2, kap/2], [0, -af, 0], [0, 0, -af]])
        agents.append(Agent(A=A, ports=[np.array([0, af, 0.0]), np.array([0, 0, af])], signals=[np.array([1.0, 0, 0])],
                            Bw=np.array([[1.0], [0], [0]]), perf=np.array([[1.0, 0, 0]])))
    links = [Link(src=(k-1) % N, sig=0, dst=k, port=0, th=th) for k in range(N)] + \
            [Link(src=(k+1) % N, sig=0, dst=k, port=1, th=th) for k in range(N)]
    return Network(agents, links, W=np.full(N, amp), sins=[(amp, om, k - np.pi/2) for k in range(N)])
net = cring(N)
A, BE, Bw, P, S = net.matrices()
c = compositional(net, npts=40001)
print("neutral consensus ring: rho(Gamma) = %.6f (row sums %s)" % (c["rho"], c["Gamma"].sum(1).round(6)))
ones = np.ones(A.shape[0])
# exact invariance check of the consensus direction: A 1 = 0 in rational arithmetic
exact = all(sum(Fraction(float(a)) for a in row) == 0 for row in A)
print("  A 1 = 0 exactly:", exact, " eig max Re", max(np.linalg.eigvals(A).real))
V0 = ones[:, None] / np.sqrt(len(ones)); V1 = null_space(V0.T)
A11 = V1.T @ A @ V1
print("  quotient A11 max Re eig %.4f" % max(np.linalg.eigvals(A11).real))
Rd = (np.eye(N) - np.ones((N, N))/N) @ P
print("  Rd V0 =", np.abs(Rd @ V0).max())
Gd = tv(A11, V1.T @ BE, Rd @ V1, npts=60001); nd = peak_gain(A11, V1.T @ Bw, Rd @ V1, npts=60001) @ net.W
exd, _ = sinusoid_steady(A11, V1.T @ Bw, Rd @ V1, net.sins)
half = np.array([0.05]*len(net.links))
print("  disagreement bound: spike %.4f, +L1 noise %.4f, +exact sin %.4f" % ((Gd@half).max(), (Gd@half+nd).max(), (Gd@half+exd).max()))
for kind in ["sin", "const", "bang"]:
    rng = np.random.default_rng(5)
    if kind == "sin":
        s = Sim(net, noise="sin")
    elif kind == "const":
        s = Sim(net, noise="bang", switch=[([0.0], [1.0])]*N)
    else:
        s = Sim(net, noise="bang", switch=[([0.0] + list(np.sort(rng.uniform(0, 100, 40))), list(rng.choice([-1.0, 1.0], 41))) for _ in range(N)])
    X0 = rng.uniform(-1, 1, A.shape[0])
    r = s.run(X0, 100.0, late=40.0, rec_every=5)
    ts = np.array([t for t,_ in r["trace"]]); Xs = np.array([x for _,x in r["trace"]])
    D = Xs - Xs.mean(axis=1, keepdims=True)
    lim = (Gd@half + (exd if kind == "sin" else nd)).max()
    print("  %s noise: sim late max disagreement %.4f (bound %.4f), late max |x| %.3f, mean at T %.3f, spikes/s/link %.2f" % (
        kind, np.abs(D[ts >= 40]).max(), lim, np.abs(Xs[ts >= 40]).max(), Xs[-1].mean(), r["counts"].sum()/100/len(net.links)), round(time.time()-t0,1), flush=True)
