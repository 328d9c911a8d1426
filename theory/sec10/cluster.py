import numpy as np, sys
from net import peak_gain, tv
def cluster_bound(m, a=3.5, b=1.5, af=20.0, W=0.3, h=0.05, npts=100001):
    n = 2*m
    A = np.zeros((n,n)); 
    for i in range(m):
        A[2*i,2*i] = -a; A[2*i,2*i+1] = b; A[2*i+1,2*i+1] = -af
        if i>0: A[2*i+1, 2*(i-1)] = af   # internal link from agent i-1 to i (continuous part)
    Jp = np.zeros(n); Jp[1] = af
    Jcols = np.zeros((n,m))
    for i in range(m): Jcols[2*i+1, i] = af
    Bw = np.zeros((n,m))
    for i in range(m): Bw[2*i, i] = 1
    S = np.zeros((1,n)); S[0, 2*(m-1)] = 1
    Pf = np.zeros((m,n))
    for i in range(m): Pf[i,2*i] = 1
    R = np.vstack([S, Pf])
    g = peak_gain(A, Jp[:,None], R, npts=npts)[:,0]
    eta = tv(A, -Jcols, R, npts=npts)
    nu = peak_gain(A, Bw, R, npts=npts) @ np.full(m, W)
    Gc = g[0]
    Y = (eta[0].sum()*h + nu[0])/(1-Gc)
    Ys = eta[0].sum()*h/(1-Gc)
    perf = g[1:]*Y + eta[1:].sum(1)*h + nu[1:]
    perf_s = g[1:]*Ys + eta[1:].sum(1)*h
    return Gc, perf.max(), perf_s.max(), Y, Ys
for m in [int(x) for x in sys.argv[1:]]:
    Gc, p, ps, Y, Ys = cluster_bound(m)
    print(f"cluster m={m}: Gamma={Gc:.5f} cluster max bound={p:.4f} (spike {ps:.4f}); last agent (m-hop neighbourhood) {Y:.4f} (spike {Ys:.4f})")
