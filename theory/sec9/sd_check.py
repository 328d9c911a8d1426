import numpy as np, math, time, sys
from bnd import *
from loops import A_T, Be_T
from judge import Sim, Link
kap=1.0; dl=0.05; b=1.5
r=np.array([[1.0,0.0]])
hh=1e-4
_,H=H_of(A_T,r,Be_T,h=hh); H=H[:,0,0]
pos=hh*np.clip(H,0,None).sum(); neg=hh*np.clip(-H,0,None).sum()
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
pk=peak_row(A_T,r)[0]
box=kap*dl*(pos+neg)    # q(0)=0: E in [-kap dl, kap dl]
r0=0.5
Ylim=box+min(amp[0],l1d[0]); Yall=pk*r0+box+l1d[0]
print(f'loop T + SD (kappa={kap}, delta={dl}, b={b}): limsup bound {Ylim:.4f} (L1 dist {box+l1d[0]:.4f}); all-time (r0={r0}) {Yall:.4f} < b: margin {b/Yall-1:.3f}')
print(f'  switching interval >= 2 kappa delta/(b+Y) = {2*kap*dl/(b+Yall):.4f}, <= 2 kappa delta/(b-Y) = {2*kap*dl/(b-Yall):.4f}; idle {b/(4*kap*dl):.3f} periods/s')
def sim(x0,ph,b=b,T=20.0,q0=0.0,z0=1.0):
    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]), th=np.zeros((1,2)),
                model="sd", b=b, delta=dl, kappa=kap, q0=np.array([q0]), z0=np.array([z0]))
    s=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3)
    return s.run(np.array([x0, 0.0]), T, window=(T/2, T))
wl=0; wa=0; sw=np.inf; nsw=0
for x0 in (-r0,0,r0):
    for ph in (-math.pi/2,0.0,1.5,3.0):
        for z0 in (1.0,-1.0):
            o=sim(x0,ph,z0=z0)
            wl=max(wl,o['xmax_win']); wa=max(wa,o['sdev'][0][0]); sw=min(sw,o['sw_min'][0]); nsw=max(nsw,o['switches'][0]/20)
print(f'  sim: late max {wl:.4f}, all-time {wa:.4f}, shortest switching interval {sw:.4f}, switches/s up to {nsw:.1f}')
# idle: s = 0 open loop
A0=np.zeros((1,1))
lk=Link(S=np.array([[1.0]]),s0=np.zeros(1),J=np.zeros((1,1)),th=np.zeros((1,2)),model="sd",b=b,delta=dl,kappa=kap,q0=np.array([0.0]))
o=Sim(A0,[lk],n_p=1).run(np.array([0.0]),10.0)
print(f'  idle (s=0): {o["switches"][0]/10/2:.3f} periods/s')
# just outside: b below the needed feedback: escapes
for bb,x0 in ((0.4,0.5),(0.3,1.0)):
    Yb=pk*x0+kap*dl*(pos+neg)+l1d[0]
    o=sim(x0,-math.pi/2,b=bb,T=15.0)
    print(f'  outside: b={bb}, r0={x0}: Y_all={Yb:.4f} >= b -> refused; sim escapes: {o["escaped"] or o["xmax_all"]>100} (max |x| {o["xmax_all"]:.3g})')
