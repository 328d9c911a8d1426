# postpone where it binds: backlog decays with the transient (exponential ansatz |s - s0| <= b + A e^{-sig t})
import numpy as np, math, sys
from bnd import *
from judge import Sim, Link
from scipy.linalg import expm
from scipy.optimize import brentq
Delta=0.05
kf=float(sys.argv[1]) if len(sys.argv)>1 else 0.5
plant=float(sys.argv[2]) if len(sys.argv)>2 else -1.0
r0=float(sys.argv[3]) if len(sys.argv)>3 else 3.0
A_cl=np.array([[plant,-kf],[20.0,-20.0]]); Be=np.array([0.0,20.0]); r=np.array([[1.0,0.0]])
alp=-max(np.linalg.eigvals(A_cl).real)
hH=1e-4
_,H=H_of(A_cl,r,Be,h=hH); H=H[:,0,0]
pos=hH*np.clip(H,0,None).sum(); neg=hH*np.clip(-H,0,None).sum()
amp,l1d=sin_resp(A_cl,np.array([1.0,0]),r,0.5,3.0); dist_all=l1d[0]; dist_lim=min(amp[0],l1d[0])
pk=peak_row(A_cl,r)[0]
def box(lo,hi): return max(pos*hi-neg*lo, -pos*lo+neg*hi)
b=box(-Delta,Delta)+dist_all   # permanent part (ideal box + disturbance), all-time
def env_c(sig):
    E=expm(A_cl*1e-3); X=np.eye(2); c=0
    for k in range(int(40/alp/1e-3)):
        c=max(c,np.linalg.norm(r@X)*math.exp(sig*k*1e-3)); X=E@X
    return c
def Hsig(sig):
    u=np.arange(H.shape[0])*hH
    return hH*np.sum(np.abs(H)*np.exp(sig*u))
def backlog(A,sig,rate):
    """O = sup backlog and T_d = drain time for demand g = b + A e^{-sig t} against service rate."""
    if b>=rate: return math.inf, math.inf
    if A+b<=rate: return 0.0, 0.0
    us=math.log(A/(rate-b))/sig
    I=lambda t: (b-rate)*t+(A/sig)*(1-math.exp(-sig*t))
    O=I(us)
    Td=brentq(I,us,us+10*(A/sig)/(rate-b)+10)
    return O,Td
def sim(tau,x0,ph,mode="postpone",T=12.0):
    A = np.array([[plant, -kf], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), refractory=tau, mode=mode)
    s=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3)
    return s.run(np.array([x0, 0.0]), T, window=(T/2, T))
print(f'loop: x\'=({plant})x-{kf}x_f+d, G_E={pos+neg:.4f}, alpha={alp:.3f}, b(perm)={b:.4f}, ideal all-time Y={pk*r0+b:.4f} (r0={r0}) never binds for tau<={Delta/(pk*r0+b):.4f}; drain condition tau<{Delta/b:.4f}')
for tau in [float(x) for x in (sys.argv[4].split(',') if len(sys.argv)>4 else ['0.03','0.06','0.1'])]:
    best=None
    for frac in (0.3,0.5,0.7,0.9):
        sig=frac*alp; c=env_c(sig); hs=Hsig(sig)
        A=c*r0
        ok=False
        for _ in range(300):
            O,Td=backlog(A,sig,Delta/tau)
            if not math.isfinite(O): break
            An=c*r0+hs*O*math.exp(sig*Td)
            if An>1e4: break
            if abs(An-A)<1e-12*An: ok=True; break
            A=An
        if not ok: continue
        Ab=A*(1+1e-6); O,Td=backlog(Ab,sig,Delta/tau)
        if not c*r0+hs*O*math.exp(sig*Td)<Ab: continue
        O,Td=backlog(Ab,sig,Delta/tau)
        if best is None or b+Ab<best[0]: best=(b+Ab,sig,Ab,O,Td)
    if best is None:
        print(f'tau={tau}: no closure'); continue
    Y,sig,Ab,O,Td=best
    worst=0; wl=0; bind=0; xim=0; isi=np.inf
    for x0 in (-r0,-r0/2,r0/2,r0):
        for ph in (-math.pi/2,0.0,1.5,3.0):
            o=sim(tau,x0,ph)
            worst=max(worst,o['sdev'][0][0]); wl=max(wl,o['xmax_win']); bind+=int(o.get('postponed',0)>0)
            xim=max(xim,o.get('xi_max',0)); isi=min(isi,o['isi'][0].min())
    rho=box(-Delta,Delta)+dist_lim
    print(f'tau={tau}: sigma={sig:.3f} A={Ab:.4f} O={O:.4f} T_d={Td:.3f}; all-time bound b+A={Y:.4f} sim sup|x|={worst:.4f}; max potential at a postponed fire {xim:.4f} <= Delta+O={Delta+O:.4f}; '
          f'limsup (ideal box) {rho:.4f} sim late {wl:.4f}; binding runs {bind}/16; min isi {isi:.4f}')
