import numpy as np, math, time, sys
from bnd import *
from judge import Sim, Link
Delta=0.05
om=math.pi; zeta=0.02; kfb=1.0; lam=20.0
# X = (p, v, x_f): p'=v, v'=-om^2 p - 2 zeta om v - kfb x_f + d, x_f' = -lam x_f + lam y_s
A_cl=np.array([[0,1,0],[-om**2,-2*zeta*om,-kfb],[lam,0,-lam]],float)
A_sp=np.array([[0,1,0],[-om**2,-2*zeta*om,-kfb],[0,0,-lam]],float)
Be=np.array([0,0,lam],float); r=np.array([[1.0,0,0]])
print('eig',np.linalg.eigvals(A_cl))
hh=1e-3
_,K=grid(A_cl,r,Be,h=hh,span=25); K=K[:,0,0]
_,H=H_of(A_cl,r,Be,h=hh,span=25); H=H[:,0,0]
G=abs(K[0])+l1(H,hh)
Kp=np.clip(K,0,None); Km=np.clip(-K,0,None)
Tw=1.0; 
def bins(f,Tw):
    nb=int(round(Tw/hh)); n=f.shape[0]//nb
    return f[:n*nb].reshape(n,nb).max(axis=1).sum()
gap=int(round(Tw/hh))
for m in (1,):
    # a lost + spike changes x by -Delta K(lag), a lost - spike by +Delta K(lag)
    dp_up=Delta*spaced_sum_fast(Km,gap)+Delta*spaced_sum_fast(Kp,gap)   # same for the other sign (Delta equal)
    bins_split=m*Delta*(bins(Kp,Tw)+bins(Km,Tw))
    bins_abs=m*Delta*bins(np.abs(K),Tw)
    print(f'm={m} T_w={Tw}: DP (exact over point sets) {dp_up:.4f}; bins K+ and K- (sketch) {bins_split:.4f}; bins |K| (sketch says beaten) {bins_abs:.4f}; G_E {G:.3f} sup|K| {abs(K).max():.4f}')
# m = 2: interleaving bound and exact DP with state (previous point)
def dp_m2(f,gap_w,gap_t):
    n=f.shape[0]
    # V[j] for sets whose last point is j, with the previous point's index p: need j - p >= gap_t and next point q: q - p >= gap_w
    # state: (last, second last) compressed: best[j][d] where d = j - prev in [gap_t, gap_w) or "far" (>= gap_w)
    W=gap_w
    NEG=-1e300
    best=np.full((n,W+1),NEG)  # d index: d in [0..W-1] actual distance, W = far/none
    run_far=np.full(n+1,NEG)   # max over j' <= k of max_d best[j'][*]  (for far predecessors)
    top=np.full(n,NEG)
    out=0.0
    prefix=np.full(n+1,NEG)  # prefix max of top
    for j in range(n):
        # prev point p with j - p >= W: any state of p allowed (since the point before p is >= gap_t before p, and next after j)
        cand_far=f[j]+max(0.0, prefix[j-W+1] if j-W+1>=0 else 0.0) if True else 0
        # careful: if no previous point at all: f[j]
        best[j,W]=max(f[j], f[j]+(prefix[j-W+1] if j-W+1>=0 else NEG))
        # prev point p = j - d with gap_t <= d < W: the point before p must be >= W before j: i.e. p's own d' with d + d' >= W, or p had none/far
        for d in range(gap_t,W):
            p=j-d
            if p<0: break
            # states of p: d' >= W - d  (including far index W)
            vals=best[p,max(W-d,0):]
            v=vals.max()
            if v>NEG/2: best[j,d]=f[j]+v
        top[j]=best[j].max()
        prefix[j+1]=max(prefix[j],top[j]) if j>0 else top[j]
        out=max(out,top[j])
    return out
# coarser grid for the m=2 DP
hc=1e-2; sub=int(round(hc/hh))
Kpc=Kp[:Kp.shape[0]//sub*sub].reshape(-1,sub).max(axis=1); Kmc=Km[:Km.shape[0]//sub*sub].reshape(-1,sub).max(axis=1)
gw=int(round(Tw/hc)); tau_isi=0.05; gt=max(1,int(math.floor(tau_isi/hc)))
ex=Delta*(dp_m2(Kpc,gw,gt)+dp_m2(Kmc,gw,gt))
inter=2*Delta*(spaced_sum_fast(Kpc,max(gw,2*gt))+spaced_sum_fast(Kmc,max(gw,2*gt)))
bins2=2*Delta*(bins(Kp,Tw)+bins(Km,Tw))
print(f'm=2 T_w={Tw} (ISI>= {tau_isi}): exact DP {ex:.4f}; interleaving 2 S(T_w) {inter:.4f}; bins (sketch) {bins2:.4f}')
