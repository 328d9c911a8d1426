import numpy as np, math, time
from bnd import *
from loops import A_T, Be_T
from judge import Sim, Link
Delta=0.05
r=np.array([[1.0,0.0]])
h,K=grid(A_T,r,Be_T,h=1e-4); K=K[:,0,0]; absK=np.abs(K); K1=l1(K,h)
_,H=H_of(A_T,r,Be_T,h=1e-4); G=l1(H[:,0,0],h)
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
pk=peak_row(A_T,r)[0]
dist_all=l1d[0]; dist_lim=min(amp[0],l1d[0])
def Phi(Y, F, tau):
    # both neurons: Y^+ = Y^- = Y (s0 = 0)
    S=window_sums(absK,h,tau,tau+Delta/Y)
    return F+Y*min(2*S,K1)
def close(F,tau,Y=None):
    Y=F if Y is None else Y
    for _ in range(500):
        Yn=Phi(Y,F,tau)
        if Yn>50: return None
        if abs(Yn-Y)<1e-12*Y: break
        Y=Yn
    Yb=Y*(1+1e-6)
    if not Phi(Yb,F,tau)<Yb: return None
    # iterate down from Yb
    Yc=Yb
    for _ in range(200):
        Yc=Phi(Yc,F,tau)
    return Yc
def sim(tau, x0, phase=-math.pi/2, T=20.0):
    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), refractory=tau, mode="clamp")
    s=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, phase)], n_p=1, hsub=2e-3)
    return s.run(np.array([x0, 0.0]), T, window=(T/2, T))
for tau in (0.005,0.01):
    # largest r0 with closure
    lo,hi=0.0,5.0
    for _ in range(30):
        m=(lo+hi)/2
        if close(pk*m+Delta*G+dist_all,tau) is None: hi=m
        else: lo=m
    r0max=lo
    for r0 in (0.5*r0max, r0max*0.99):
        Yall=close(pk*r0+Delta*G+dist_all,tau)
        # limsup: iterate down from Yall with limsup forcing, spacing from current Y
        Yl=Yall
        for _ in range(300):
            Yl=Phi(Yl,Delta*G+dist_lim,tau)
        worst_all=0; worst_lim=0; minisi=np.inf
        t0=time.time()
        for x0 in (-r0, -r0/2, 0, r0/2, r0):
            for ph in (-math.pi/2, 0.0, 1.0, 2.5):
                o=sim(tau,x0,ph)
                worst_all=max(worst_all,o['sdev'][0][0]); worst_lim=max(worst_lim,o['xmax_win'])
                minisi=min(minisi,o['isi'][0].min())
        print(f"tau={tau} r0max={r0max:.4f} r0={r0:.4f} Y_all={Yall:.4f} sim sup|x|={worst_all:.4f} "
              f"limsup bound={Yl:.4f} sim late max={worst_lim:.4f} dwell bound={tau+Delta/Yall:.5f} sim min isi={minisi:.5f} ({time.time()-t0:.1f}s)")
