# postpone semantics where the refractory period binds: enlarged box (overshoot O), low-gain loop W
import numpy as np, math
from bnd import *
from judge import Sim, Link
from scipy.linalg import expm
Delta=0.05; kf=0.5
A_cl=np.array([[-1.0,-kf],[20.0,-20.0]]); Be=np.array([0.0,20.0]); r=np.array([[1.0,0.0]])
_,H=H_of(A_cl,r,Be,h=1e-4); H=H[:,0,0]; hH=1e-4
pos=hH*np.clip(H,0,None).sum(); neg=hH*np.clip(-H,0,None).sum()
amp,l1d=sin_resp(A_cl,np.array([1.0,0]),r,0.5,3.0); dist_all=l1d[0]; dist_lim=min(amp[0],l1d[0])
pk=peak_row(A_cl,r)[0]
def box(lo,hi): return max(pos*hi-neg*lo, -pos*lo+neg*hi)
sig=0.5*(-max(np.linalg.eigvals(A_cl).real))
E=expm(A_cl*1e-3); X=np.eye(2); c=0
for k in range(20000):
    c=max(c,np.linalg.norm(r@X)*math.exp(sig*k*1e-3)); X=E@X
print('G_E',pos+neg,'peak',pk,'sigma',sig,'c',c,'dist all',dist_all)
def overshoot(Ginf,G0,rate):
    if Ginf>=rate: return math.inf
    if G0+Ginf<=rate: return 0.0
    us=math.log(G0/(rate-Ginf))/sig
    return (Ginf-rate)*us+(G0/sig)*(1-math.exp(-sig*us))
def pp_bound(tau,r0):
    O=0.0
    for _ in range(500):
        b=box(-Delta-O,Delta+O)+dist_all
        On=overshoot(b,c*r0,Delta/tau)
        if not math.isfinite(On) or On>100: return None
        if abs(On-O)<1e-14: break
        O=On
    Ob=O*(1+1e-6)+1e-12
    b=box(-Delta-Ob,Delta+Ob)+dist_all
    if not overshoot(b,c*r0,Delta/tau)<Ob: return None
    return Ob, pk*r0+b, b
def sim(tau,x0,ph,mode="postpone",T=12.0):
    A = np.array([[-1.0, -kf], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), refractory=tau, mode=mode)
    s=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3)
    return s.run(np.array([x0, 0.0]), T, window=(T/2, T))
r0=3.0
Yid=pk*r0+box(-Delta,Delta)+dist_all
print('ideal all-time Y',Yid,'never binds for tau <=',Delta/Yid)
for tau in (0.03,0.06,0.1):
    res=pp_bound(tau,r0)
    if res is None:
        print('tau',tau,'no closure'); continue
    O,Y,b=res
    rho=box(-Delta,Delta)+dist_lim
    worst=0; wl=0; bind=0; xim=0; isi=np.inf
    for x0 in (-r0,-r0/2,r0/2,r0):
        for ph in (-math.pi/2,0.0,1.5,3.0):
            o=sim(tau,x0,ph)
            worst=max(worst,o['sdev'][0][0]); wl=max(wl,o['xmax_win']); bind+=int(o.get('postponed',0)>0)
            xim=max(xim,o.get('xi_max',0)); isi=min(isi,o['isi'][0].min())
    print(f'tau={tau}: O={O:.4f} (Delta+O={Delta+O:.4f}, max potential at a postponed fire {xim:.4f}); all-time bound {Y:.4f}, sim sup|x| {worst:.4f}; '
          f'limsup: rho tau = {rho*tau:.4f} < Delta -> ideal bound {rho:.4f}, sim late max {wl:.4f}; binding runs {bind}/16; min isi {isi:.4f} >= tau')
