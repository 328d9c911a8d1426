import numpy as np, math, time
from bnd import *
from loops import A_T, Be_T
from judge import Sim, Link
from scipy.ndimage import maximum_filter1d, minimum_filter1d
Delta=0.05; s0=1.0; d=0.01
r=np.array([[1.0,0.0]]); hh=1e-4
_,K=grid(A_T,r,Be_T,h=hh); K=K[:,0,0]
_,H=H_of(A_T,r,Be_T,h=hh); H=H[:,0,0]; G=l1(H,hh)
pos=hh*np.clip(H,0,None).sum(); neg=hh*np.clip(-H,0,None).sum()
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0); pk=peak_row(A_T,r)[0]
m=int(round(d/hh)); Kd=K.copy(); Kd[m:]-=K[:K.shape[0]-m]; g=l1(Kd,hh)
def gJ(M,J,h):
    mm=int(round(J/h))
    mx=maximum_filter1d(M,size=mm+1,origin=mm//2); mn=minimum_filter1d(M,size=mm+1,origin=mm//2)
    out=np.maximum(np.abs(M-mx),np.abs(M-mn)); out[:mm+1]=np.maximum(out[:mm+1],np.abs(M[:mm+1])); return out
def box(lo,hi): return max(pos*hi-neg*lo,-pos*lo+neg*hi)
for J in (0.005,0.02):
    gj=gJ(K,J,hh)
    res={}
    for nm,Fx in (('lim',min(amp[0],l1d[0])),('all',pk*0.2+l1d[0])):
        # J1: widened box [lo - J Y^-, hi + J Y^+], Y^+ = s0 + dev, Y^- = (dev - s0)^+
        dev=Fx+box(-Delta,Delta)
        for _ in range(300):
            Yp=s0+dev; Ym=max(0,dev-s0)
            dn=(Fx+box(-Delta-J*Ym,Delta+J*Yp))/(1-g)
            if abs(dn-dev)<1e-12: break
            dev=dn
        J1=dev
        # J2: E(t-d) box + in-flight pulses of neuron 1 only (one-sign channel: dev < s0)
        dev=Fx+box(-Delta,Delta)
        for _ in range(300):
            Yp=s0+dev
            F=Delta*spaced_sum_fast(gj,int(math.floor(Delta/Yp/hh)))
            if dev>=s0: F*=2
            dn=(Fx+box(-Delta,Delta)+F)/(1-g)
            if abs(dn-dev)<1e-12: break
            dev=dn
        res[nm]=(J1,dev)
    wl=0; wa=0
    for x0 in (-0.2,0.2):
        for jt in (lambda li,c,l,t,k: J*(k%2), lambda li,c,l,t,k: J*((k//3)%2), (lambda gg:(lambda li,c,l,t,k: gg.uniform(0,J)))(np.random.default_rng(1))):
            for ph in (-math.pi/2,1.0):
                lk=Link(S=np.array([[1.0,0]]),s0=np.array([s0]),J=np.array([[0],[20.0]]),th=np.full((1,2),Delta),delay=d,jitter=jt)
                o=Sim(np.array([[1.0,-4.0],[0.0,-20.0]]),[lk],dist=[(np.array([1.0,0]),0.5,3.0,ph)],const=np.array([0.0,-20.0*s0]),n_p=1).run(np.array([x0,0.0]),20.0,window=(10,20))
                wl=max(wl,o['xmax_win']); wa=max(wa,o['sdev'][0][0])
    print(f'offset loop s0={s0}, d={d}, J={J}: limsup J1 {res["lim"][0]:.4f} J2 {res["lim"][1]:.4f} sim {wl:.4f}; all-time (r0=0.2) J1 {res["all"][0]:.4f} J2 {res["all"][1]:.4f} sim {wa:.4f}')
