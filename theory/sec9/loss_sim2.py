import numpy as np, math, time, sys
from scipy.stats import binom
exec(open('loss_check.py').read().split("Tw=1.0;")[0])
Tw=1.0
amp,l1d=sin_resp(A_cl,np.array([0,1.0,0]),r,0.6,2.0)
pk=peak_row(A_cl,r)[0]
loss=Delta*spaced_sum_fast(Km,int(round(Tw/hh)))+Delta*spaced_sum_fast(Kp,int(round(Tw/hh)))
r0=0.3
lim=Delta*G+min(amp[0],l1d[0])+loss
allt=pk*r0+Delta*G+l1d[0]+loss
print(f'loop R bounds: limsup {lim:.4f} (ideal part {lim-loss:.4f}, loss part {loss:.4f}); all-time (r0={r0}) {allt:.4f}')
def mk(drop=None):
    link=Link(S=np.array([[1.0,0,0]]),s0=np.zeros(1),J=np.array([[0],[0],[lam]],float),th=np.full((1,2),Delta),drop=drop)
    return Sim(A_sp,[link],dist=[(np.array([0,1.0,0]),0.6,2.0,0.0)],n_p=1,hsub=5e-3)
class Bern:
    def __init__(s,p,seed): s.rng=np.random.default_rng(seed); s.p=p; s.last={0:-1e9,1:-1e9}; s.n=0
    def __call__(s,c,l,t,k):
        if s.rng.random()<s.p and t-s.last[l]>=Tw: s.last[l]=t; s.n+=1; return True
        return False
class Greedy:
    """drop a spike when its kernel value at the target time is large (online, window-constrained)"""
    def __init__(s,tstar,sgn,thr): s.tstar=tstar; s.sgn=sgn; s.thr=thr; s.last={0:-1e9,1:-1e9}
    def __call__(s,c,l,t,k):
        u=s.tstar-t
        if u<0 or t-s.last[l]<Tw: return False
        i=int(u/hh); kv=K[i] if i<K.shape[0] else 0.0
        sig=1 if l==0 else -1
        if -sig*kv*s.sgn>s.thr: s.last[l]=t; return True
        return False
worst_l=0; worst_a=0; t0=time.time()
T=60.0
for x0 in (-r0,r0):
    for dr in [None,Bern(0.3,1),Bern(1.0,2)]+[Greedy(ts,sg,th) for ts in (50.0,55.0) for sg in (1,-1) for th in (0.1,0.2)]:
        o=mk(dr).run(np.array([x0,0,0.0]),T,window=(40,60))
        worst_l=max(worst_l,o['xmax_win']); worst_a=max(worst_a,o['sdev'][0][0])
print(f'sim: late max {worst_l:.4f}, all-time {worst_a:.4f} ({time.time()-t0:.0f}s)')
# Bernoulli statement
Y=allt; tau=Delta/Y; nw=int(math.floor(Tw/tau))+1
for p in (1e-3,1e-2):
    for Thor in (60.0,3600.0):
        NT=int(math.floor(Thor/tau))+1
        P=2*NT*binom.sf(1,nw,p)   # two neurons, P(Bin(nw,p) >= 2)
        print(f'p={p} horizon {Thor}s: n_w={nw}, N_T={NT}: P(some window has > 1 loss) <= {min(P,1):.3g}')
