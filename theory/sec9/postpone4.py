# postpone where it binds: time-resolved backlog fixed point on functions (grid), loop x'=p x - kf x_f + d
import numpy as np, math, sys
from bnd import *
from judge import Sim, Link
from scipy.linalg import expm
Delta=0.05
kf=float(sys.argv[1]); plant=float(sys.argv[2]); r0=float(sys.argv[3]); taus=[float(x) for x in sys.argv[4].split(',')]
A_cl=np.array([[plant,-kf],[20.0,-20.0]]); Be=np.array([0.0,20.0]); r=np.array([[1.0,0.0]])
alp=-max(np.linalg.eigvals(A_cl).real)
w=1e-3
_,Hg=H_of(A_cl,r,Be,h=w); Hg=np.abs(Hg[:,0,0])
hH=1e-4; _,H=H_of(A_cl,r,Be,h=hH); H=H[:,0,0]
pos=hH*np.clip(H,0,None).sum(); neg=hH*np.clip(-H,0,None).sum()
amp,l1d=sin_resp(A_cl,np.array([1.0,0]),r,0.5,3.0); dist_all=l1d[0]; dist_lim=min(amp[0],l1d[0])
def box(lo,hi): return max(pos*hi-neg*lo, -pos*lo+neg*hi)
b=box(-Delta,Delta)+dist_all
Tg=30.0; n=int(Tg/w)
E=expm(A_cl*w); X=np.eye(2); tr=np.empty(n)
for k in range(n):
    tr[k]=np.linalg.norm(r@X); X=E@X
# upper envelope of ||r exp(At)|| r0 on cells: running max over [k w,(k+1) w] ~ max of ends (fine grid)
tr=np.maximum(tr,np.concatenate([tr[1:],tr[-1:]]))*r0*(1+1e-3)
Hw=Hg[:n]*w  # cell integrals of |H| (approx)
def Rof(beta):
    return np.convolve(beta,Hw)[:n]
def solve(tau, eps=1e-6):
    rate=Delta/tau
    if b>=rate: return None
    def Phi(phi):
        g=b+phi; beta=np.empty(n); acc=0.0
        for k in range(n):
            acc=max(0.0,acc+(g[k]-rate)*w); beta[k]=acc+max(0.0,g[k]-rate)*w
        return tr+Rof(beta), beta
    phi=tr.copy()
    for it in range(400):
        phin=Phi(phi)[0]+eps          # the fixed point of Phi + eps: Phi(phi) = phi - eps < phi
        if phin.max()>1e3: return None
        if np.abs(phin-phi).max()<1e-3*eps: break
        phi=phin
    out,beta=Phi(phi)
    if not np.all(out<phi-eps/2): return None
    return b+phi, beta
def sim(tau,x0,ph,mode="postpone",T=12.0):
    A = np.array([[plant, -kf], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), refractory=tau, mode=mode)
    s=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3)
    return s.run(np.array([x0, 0.0]), T, window=(T/2, T))
print(f"loop x'={plant}x-{kf}x_f+d: G_E={pos+neg:.4f} b={b:.4f} ideal all-time {tr.max()+b:.4f} never binds tau<={Delta/(tr.max()+b):.4f}, drain needs tau<{Delta/b:.4f}")
for tau in taus:
    res=solve(tau)
    if res is None:
        print('tau',tau,'no closure'); continue
    bound,beta=res
    worst=0; wl=0; bind=0; xim=0; isi=np.inf
    for x0 in (-r0,-r0/2,r0/2,r0):
        for ph in (-math.pi/2,0.0,1.5,3.0):
            o=sim(tau,x0,ph)
            worst=max(worst,o['sdev'][0][0]); wl=max(wl,o['xmax_win']); bind+=int(o.get('postponed',0)>0)
            xim=max(xim,o.get('xi_max',0)); isi=min(isi,o['isi'][0].min())
    rho=box(-Delta,Delta)+dist_lim
    print(f"tau={tau}: all-time bound {bound.max():.4f} sim sup|x| {worst:.4f}; backlog bound {beta.max():.4f} (Delta+O={Delta+beta.max():.4f}, sim max potential at a postponed fire {xim:.4f}); drained by t={np.nonzero(beta>0)[0].max()*w if (beta>0).any() else 0:.2f}; limsup ideal {rho:.4f} sim late {wl:.4f}; binding runs {bind}/16; min isi {isi:.4f}")
