"""m-hop neighbourhood compositional bound (general networks) and random networks."""
import numpy as np
from scipy.linalg import block_diag
from net import Agent, Link, Network, peak_gain, tv, compositional, monolithic

def upstream(net, k, r):
    S = {k}; frontier = {k}
    for _ in range(r):
        new = {l.src for l in net.links if l.dst in frontier} - S
        S |= new; frontier = new
    return sorted(S)

def sub_kernels(net, agents, k, npts=60001):
    """Sub-network of `agents` (continuous internal links), rows = signals + perf of agent k.
    Returns gains from boundary signals, TV gains of the E of every link received inside, noise gains."""
    pos = {a: i for i, a in enumerate(agents)}
    offs = np.cumsum([0] + [net.agents[a].A.shape[0] for a in agents]); n = offs[-1]
    A = block_diag(*[net.agents[a].A for a in agents])
    def g(a, v):
        out = np.zeros(n); out[offs[pos[a]]:offs[pos[a]+1]] = v; return out
    bcols, bsig, ecols, elinks = [], [], [], []
    for li, l in enumerate(net.links):
        if l.dst not in pos: continue
        J = g(l.dst, net.agents[l.dst].ports[l.port])
        ecols.append(-J); elinks.append(li)
        if l.src in pos:
            A += np.outer(J, g(l.src, net.agents[l.src].signals[l.sig]))
        else:
            bcols.append(J); bsig.append((l.src, l.sig))
    ak = net.agents[k]
    rows = [g(k, r) for r in ak.signals] + [g(k, r) for r in ak.perf]
    R = np.array(rows)
    Bw = block_diag(*[net.agents[a].Bw for a in agents])
    W = np.concatenate([net.W[net.woff[a]:net.woff[a+1]] for a in agents])
    G = peak_gain(A, np.array(bcols).T, R, npts=npts) if bcols else np.zeros((len(R), 0))
    E = tv(A, np.array(ecols).T, R, npts=npts)
    nu = peak_gain(A, Bw, R, npts=npts) @ W
    return dict(G=G, bsig=bsig, E=E, elinks=elinks, nu=nu, nsig=len(ak.signals))

def nbhd_bound(net, r, npts=60001):
    sigs = sorted({(l.src, l.sig) for l in net.links}); idx = {s: i for i, s in enumerate(sigs)}
    ns = len(sigs); half = np.array([(l.th[0]+l.th[1])/2 for l in net.links])
    Gam = np.zeros((ns, ns)); beta = np.zeros(ns)
    perfG, perfb = [], []
    for k in range(len(net.agents)):
        K = sub_kernels(net, upstream(net, k, r), k, npts)
        spike = K["E"] @ half[K["elinks"]] + K["nu"]
        for p in range(K["nsig"]):
            if (k, p) in idx:
                i = idx[(k, p)]
                for c, b in enumerate(K["bsig"]): Gam[i, idx[b]] += K["G"][p, c]
                beta[i] = spike[p]
        for q in range(K["nsig"], len(spike)):
            row = np.zeros(ns)
            for c, b in enumerate(K["bsig"]): row[idx[b]] += K["G"][q, c]
            perfG.append(row); perfb.append(spike[q])
    rho = max(abs(np.linalg.eigvals(Gam))) if ns else 0
    Y = np.linalg.solve(np.eye(ns) - Gam, beta)
    return rho, np.array(perfG) @ Y + np.array(perfb)

def random_net(seed, N=8, rho_target=0.7, th=0.05, W=0.1, osc=False):
    rng = np.random.default_rng(seed)
    # graph: each agent 1-3 in-links from distinct others
    links_spec = []
    for k in range(N):
        srcs = rng.choice([j for j in range(N) if j != k], size=rng.integers(1, 4), replace=False)
        links_spec += [(int(j), k) for j in srcs]
    agents_raw = []
    for k in range(N):
        n = int(rng.integers(1, 4))
        M = rng.normal(size=(n, n))
        if osc and n >= 2:
            M[:2, :2] = np.array([[0, 3.0], [-3.0, 0]]) + 0.3 * rng.normal(size=(2, 2))
        ab = max(np.linalg.eigvals(M).real)
        M = M - (ab + rng.uniform(0.5, 3.0)) * np.eye(n)
        c = rng.normal(size=n); c /= np.linalg.norm(c)
        ins = [l for l in links_spec if l[1] == k]
        bs = [rng.normal(size=n) for _ in ins]
        afs = [float(rng.uniform(5, 30)) for _ in ins]
        agents_raw.append((M, c, bs, afs))
    def build(kappa):
        agents = []
        for k, (M, c, bs, afs) in enumerate(agents_raw):
            n = M.shape[0]; m = len(bs)
            A = np.zeros((n + m, n + m)); A[:n, :n] = M
            ports = []
            for i, (b, af) in enumerate(zip(bs, afs)):
                A[:n, n + i] = kappa * b
                A[n + i, n + i] = -af
                J = np.zeros(n + m); J[n + i] = af; ports.append(J)
            sig = np.concatenate([c, np.zeros(m)])
            Bw = np.zeros((n + m, 1)); Bw[0, 0] = 1.0
            agents.append(Agent(A=A, ports=ports, signals=[sig], Bw=Bw, perf=sig[None, :]))
        links = []
        cnt = {k: 0 for k in range(N)}
        for (j, k) in links_spec:
            links.append(Link(src=j, sig=0, dst=k, port=cnt[k], th=(th, th))); cnt[k] += 1
        return Network(agents, links, W=np.full(N, W), sins=None)
    c1 = compositional(build(1.0), npts=40001)
    kappa = rho_target / c1["rho"]
    return build(kappa), kappa
