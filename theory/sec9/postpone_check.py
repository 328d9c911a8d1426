import numpy as np, math, time
from bnd import *
from loops import A_T, Be_T
from judge import Sim, Link
from scipy.linalg import expm
Delta=0.05
r=np.array([[1.0,0.0]])
_,H=H_of(A_T,r,Be_T,h=1e-4); H=H[:,0,0]; hH=1e-4
pos=hH*np.clip(H,0,None).sum(); neg=hH*np.clip(-H,0,None).sum()
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
pk=peak_row(A_T,r)[0]
dist_all=l1d[0]
def box(lo,hi): return max(pos*hi-neg*lo, -pos*lo+neg*hi)
def sim(tau,x0,mode="postpone",ph=-math.pi/2,T=20.0):
    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), refractory=tau, mode=mode)
    s=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3)
    return s,s.run(np.array([x0, 0.0]), T, window=(T/2, T))
r0=1.0
Yall=pk*r0+box(-Delta,Delta)+dist_all
tau_max=Delta/Yall
print('ideal Y_all',Yall,'tau_max (never binds)',tau_max)
# never-binding: identical trajectories
for tau in (0.9*tau_max,):
    same=True
    for x0 in (-1,-0.5,0.5,1.0):
        _,o1=sim(0.0,x0,mode="none"); _,o2=sim(tau,x0)
        d=np.abs(o1['Z'][:2]-o2['Z'][:2]).max()
        same&=(o1['counts'][0]==o2['counts'][0]).all() and d<1e-9
        print(' tau',round(tau,4),'x0',x0,'counts',o1['counts'][0].tolist(),o2['counts'][0].tolist(),'final diff',d, 'min isi', o2['isi'][0].min())
    print('identical:',same)
# decaying envelope of the x row: ||r exp(At)|| <= c exp(-sig t)
sig=2.0
ts=np.arange(0,15,1e-3); E=expm(A_T*1e-3); X=np.eye(2); c=0
for t in ts:
    c=max(c,np.linalg.norm(r@X)*math.exp(sig*t)); X=E@X
print('c(sig=2)',c)
def overshoot(Ginf,G0,rate):
    if Ginf>=rate: return math.inf
    if G0+Ginf<=rate: return 0.0
    us=math.log(G0/(rate-Ginf))/sig
    return (Ginf-rate)*us+(G0/sig)*(1-math.exp(-sig*us))
for tau in (0.06,0.1,0.15):
    O=0.0
    for _ in range(200):
        b=box(-Delta-O,Delta+O)+dist_all
        On=overshoot(b,c*r0,Delta/tau)
        if not math.isfinite(On) or On>10: O=math.inf; break
        if abs(On-O)<1e-13: O=On; break
        O=On
    if math.isfinite(O):
        Ob=O*(1+1e-6)+1e-12
        b=box(-Delta-Ob,Delta+Ob)+dist_all
        assert overshoot(b,c*r0,Delta/tau)<Ob
        Ypp=pk*r0+b
    else:
        Ypp=math.inf
    worst=0; xim=0; worst_late=0; isi=np.inf
    for x0 in (-1,-0.5,0.5,1.0):
        for ph in (-math.pi/2,0.0,1.5,3.0):
            s,o=sim(tau,x0,ph=ph)
            worst=max(worst,o['sdev'][0][0]); worst_late=max(worst_late,o['xmax_win']); isi=min(isi,o['isi'][0].min())
    print(f'tau={tau} overshoot bound O={O:.4f} all-time bound {Ypp:.4f} sim sup|x| {worst:.4f} ; limsup (ideal box, needs (rho) tau<Delta) ; sim late {worst_late:.4f}; min isi {isi:.4f} (>= tau)')
print('--- scan')
def pp_bound(tau,r0):
    O=0.0
    for _ in range(500):
        b=box(-Delta-O,Delta+O)+dist_all
        On=overshoot(b,c*r0,Delta/tau)
        if not math.isfinite(On) or On>10: return None
        if abs(On-O)<1e-14: break
        O=On
    Ob=O*(1+1e-6)+1e-12
    b=box(-Delta-Ob,Delta+Ob)+dist_all
    if not overshoot(b,c*r0,Delta/tau)<Ob: return None
    return Ob, pk*r0+b
for r0 in (0.1,0.2,0.4):
    tmax=Delta/(pk*r0+box(-Delta,Delta)+dist_all)
    lo,hi=tmax,10*tmax
    for _ in range(40):
        m=(lo+hi)/2
        if pp_bound(m,r0) is None: hi=m
        else: lo=m
    print(f'r0={r0} never-binds tau_max={tmax:.4f} enlarged-box closes up to tau={lo:.4f}')
    tau=0.5*(tmax+lo)
    O,Y=pp_bound(tau,r0)
    worst=0; xim=0; worst_late=0; bind=0
    for x0 in (-r0,-r0/2,r0/2,r0):
        for ph in (-math.pi/2,0.0,1.5,3.0):
            s,o=sim(tau,x0,ph=ph)
            worst=max(worst,o['sdev'][0][0]); worst_late=max(worst_late,o['xmax_win'])
            _,oi=sim(0.0,x0,mode="none",ph=ph)
            bind+= int(o.get("postponed",0)>0); xim=max(xim,o.get("xi_max",0))
    print(f'   tau={tau:.4f}: O={O:.4f} all-time bound {Y:.4f} sim sup|x| {worst:.4f} late {worst_late:.4f} runs where it binds {bind}/16, max potential at a postponed fire {xim:.4f} <= Delta+O {Delta+O:.4f}')
