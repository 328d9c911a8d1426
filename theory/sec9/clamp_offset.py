import numpy as np, math
from bnd import *
from loops import A_T, Be_T
from judge import Sim, Link
Delta=0.05; s0=1.0
r=np.array([[1.0,0.0]]); hh=1e-4
_,K=grid(A_T,r,Be_T,h=hh); K=K[:,0,0]; absK=np.abs(K); K1=l1(K,hh)
_,H=H_of(A_T,r,Be_T,h=hh); G=l1(H[:,0,0],hh)
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0); pk=peak_row(A_T,r)[0]
def Phi(dev,F,tau):
    Yp=s0+dev; Ym=max(0.0,-s0+dev)
    out=F+Yp*min(window_sums(absK,hh,tau,tau+Delta/Yp),K1)
    if Ym>0: out+=Ym*min(window_sums(absK,hh,tau,tau+Delta/Ym),K1)
    return out
def fp(F,tau):
    dev=F
    for _ in range(500):
        n=Phi(dev,F,tau)
        if n>50: return None
        if abs(n-dev)<1e-12: return n
        dev=n
    return dev
def sim(tau,x0,ph,T=20.0):
    A=np.array([[1.0,-4.0],[0.0,-20.0]])
    lk=Link(S=np.array([[1.0,0]]),s0=np.array([s0]),J=np.array([[0],[20.0]]),th=np.full((1,2),Delta),refractory=tau,mode="clamp")
    return Sim(A,[lk],dist=[(np.array([1.0,0]),0.5,3.0,ph)],const=np.array([0.0,-20.0*s0]),n_p=1).run(np.array([x0,0.0]),T,window=(T/2,T))
r0=0.2
for tau in (0.002,0.005):
    Fa=pk*r0+G*Delta+l1d[0]; Fl=G*Delta+min(amp[0],l1d[0])
    da=fp(Fa,tau)
    dl=da
    for _ in range(300): dl=Phi(dl,Fl,tau)
    wl=0; wa=0; bias=[]
    for x0 in (-r0,0,r0):
        for ph in (-math.pi/2,0,1.5,3):
            o=sim(tau,x0,ph); wl=max(wl,o['xmax_win']); wa=max(wa,o['sdev'][0][0])
    o=Sim(np.array([[1.0,-4.0],[0.0,-20.0]]),[Link(S=np.array([[1.0,0]]),s0=np.array([s0]),J=np.array([[0],[20.0]]),th=np.full((1,2),Delta),refractory=tau,mode="clamp")],const=np.array([0.0,-20.0*s0]),n_p=1).run(np.array([0.0,0.0]),20.0,window=(10,20))
    lossfrac=s0*tau/(Delta+s0*tau)
    print(f'offset s0={s0}, clamp tau={tau}: loss fraction s0 tau/(Delta+s0 tau)={lossfrac:.4f}; noise-free steady |x| {o["xmax_win"]:.4f} (averaged-model prediction below); all-time bound {da:.4f} sim {wa:.4f}; limsup bound {dl:.4f} sim {wl:.4f}')
    # averaged model: x = 4(phi(s0+x) - s0), phi(c) = c Delta/(Delta + c tau)
    from scipy.optimize import brentq
    f=lambda x: x-4*((s0+x)*Delta/(Delta+(s0+x)*tau)-s0)
    print('   averaged steady state x =',brentq(f,-2,2))
