import numpy as np, math, time, sys
from delay_lib import *
from judge import Sim, Link
from scipy.ndimage import maximum_filter1d, minimum_filter1d
Delta=0.05
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
def nominal_dist(A,S):
    Bd=np.zeros(A.shape[0]); Bd[0]=1.0
    a_,l_=sin_resp(A,Bd,S[None,:],0.5,3.0)
    return min(a_[0],l_[0]), l_[0], peak_row(A,S[None,:])[0]
def gJ(M,J,h):
    m=int(round(J/h))
    # window [v-J, v]: origin shift so window is trailing
    mx=maximum_filter1d(M,size=m+1,origin=(m)//2)
    mn=minimum_filter1d(M,size=m+1,origin=(m)//2)
    g=np.maximum(np.abs(M-mx),np.abs(M-mn))
    g[:m+1]=np.maximum(g[:m+1],np.abs(M[:m+1]))   # v < J: the spike may still be in flight (M(v) - 0)
    return g
def bound(d,J,r0,n=8,h=2e-4):
    gn,info=erlang_gain(d,n,h=h)
    A,S,Bv,Mp1,M=info
    dl,da,pkn=nominal_dist(A,S)
    g=gJ(M,J,h)
    def SS(Y):
        gap=int(math.floor((Delta/Y)/h))
        return 2*Delta*spaced_sum_fast(g,gap)   # two neurons, Delta each
    res=[]
    for F in (Mp1*Delta+dl, pkn*r0+Mp1*Delta+da):
        Y=F/(1-gn)
        for _ in range(200):
            Yn=(F+SS(Y))/(1-gn)
            if Yn>1e3: Y=math.inf; break
            if abs(Yn-Y)<1e-10: break
            Y=Yn
        res.append(Y)
    # sketch: (Y0+G Delta)/(1-G(d+J)) with L1 dist
    sk=(l1d[0]+G*Delta)/(1-G*(d+J)) if G*(d+J)<1 else math.inf
    return res, gn, sk
class Adv:
    """jitter strategies"""
    def __init__(self,kind,J,d,M=None,h=None,tstar=None,sign=1,seed=0):
        self.kind=kind; self.J=J; self.d=d; self.M=M; self.h=h; self.tstar=tstar; self.sign=sign
        self.rng=np.random.default_rng(seed)
    def __call__(self,li,c,l,t,k):
        J=self.J
        if self.kind=='zero': return 0.0
        if self.kind=='max': return J
        if self.kind=='rand': return self.rng.uniform(0,J)
        if self.kind=='bunch': return J if (l==0)==(self.sign>0) else 0.0
        if self.kind=='kernel':
            # response of s at t* to this spike: -sigma Delta [M(v) - M(v - j)], v = t* - t - d
            sig=1 if l==0 else -1
            best=(-np.inf,0.0)
            for j in np.linspace(0,J,9):
                v=self.tstar-t-self.d
                def Mv(u):
                    if u<0: return 0.0
                    i=int(u/self.h)
                    return self.M[i] if i<self.M.shape[0] else 0.0
                val=-sig*Delta*(Mv(v)-Mv(v-j))*self.sign
                if val>best[0]: best=(val,j)
            return best[1]
def sim(d,jit,x0,ph,T=20.0):
    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), delay=d, jitter=jit)
    s=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3)
    return s.run(np.array([x0, 0.0]), T, window=(T/2, T))
r0=0.5
d=float(sys.argv[1]) if len(sys.argv)>1 else 0.01
for J in [float(x) for x in (sys.argv[2] if len(sys.argv)>2 else '0.005,0.02,0.05').split(',')]:
    (bl,ba),gn,sk=bound(d,J,r0)
    _,info=erlang_gain(d,8); Mker=info[4]
    wl=0; wa=0; t0=time.time(); wk=None
    for x0 in (-r0,0.0,r0):
        for ph in (-math.pi/2,0.0,1.5):
            strategies=[Adv('zero',J,d),Adv('max',J,d),Adv('rand',J,d,seed=1),Adv('bunch',J,d,sign=1),Adv('bunch',J,d,sign=-1)]
            strategies+=[Adv('kernel',J,d,M=Mker,h=2e-4,tstar=ts,sign=sg) for ts in (15.0,17.3) for sg in (1,-1)]
            for st in strategies:
                o=sim(d,st,x0,ph)
                if o['xmax_win']>wl: wl=o['xmax_win']; wk=st.kind
                wa=max(wa,o['sdev'][0][0])
    print(f"d={d} J={J}: loop gain {gn:.4f}; limsup bound {bl:.4f} (sketch's formula {sk:.4f}) sim late {wl:.4f} ({wk}); all-time {ba:.4f} sim {wa:.4f} ({time.time()-t0:.0f}s)")
    sys.stdout.flush()
