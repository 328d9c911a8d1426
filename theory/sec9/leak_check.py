import numpy as np, math, time
from bnd import *
from loops import A_T, Be_T
from judge import Sim, Link
Delta=0.05
r=np.array([[1.0,0.0]])
hh=1e-4
_,K=grid(A_T,r,Be_T,h=hh); K=K[:,0,0]
_,H=H_of(A_T,r,Be_T,h=hh); H=H[:,0,0]
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
pk=peak_row(A_T,r)[0]
def boxr(f,lo,hi,atom=0.0):
    pos=hh*np.clip(f,0,None).sum()+max(atom,0); neg=hh*np.clip(-f,0,None).sum()+max(-atom,0)
    return max(pos*hi-neg*lo,-pos*lo+neg*hi)
def sim(a,x0,ph,xi0=None,T=20.0):
    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), leak=a, xi0=xi0)
    s=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3)
    return s.run(np.array([x0, 0.0]), T, window=(T/2, T))
supK=np.abs(K).max()
for a in (2.0,10.0,40.0):
    f=H+a*K
    lim=boxr(f,-Delta,Delta)+min(amp[0],l1d[0])
    lim_sketch=Delta*hh*np.abs(f).sum()+l1d[0]
    r0=0.5
    xi0=np.array([[0.9*Delta,0.0]])
    Yall=pk*r0+boxr(f,-Delta,Delta)+l1d[0]+supK*0.9*Delta
    wl=0; wa=0; isi=np.inf
    t0=time.time()
    for x0 in (-r0,0.0,r0):
        for ph in (-math.pi/2,0.0,1.5,3.0):
            for xi in (None,xi0):
                o=sim(a,x0,ph,xi)
                wl=max(wl,o['xmax_win']); wa=max(wa,o['sdev'][0][0]); isi=min(isi,o['isi'][0].min())
    dwell=(1/a)*math.log(Yall/(Yall-a*Delta)) if Yall>a*Delta else math.inf
    print(f"a={a}: |H+aK|_1={hh*np.abs(f).sum():.4f} limsup bound {lim:.4f} (L1 dist: {lim_sketch:.4f}) sim late {wl:.4f}; all-time (r0={r0}, xi0 up to 0.9D) {Yall:.4f} sim {wa:.4f}; "
          f"dwell leak {dwell:.4f} vs Delta/Y {Delta/Yall:.4f} sim min isi {isi:.4f}; silent below aDelta={a*Delta}  ({time.time()-t0:.0f}s)")
