import numpy as np, math, time
from delay_lib import *
from judge import Sim, Link
kap=1.0; dl=0.05; b=1.5
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
def bnd(d,r0,n=8):
    gn,info=erlang_gain(d,n); A,S,Bv,Mp1,M=info
    Bd=np.zeros(A.shape[0]); Bd[0]=1
    a_,l_=sin_resp(A,Bd,S[None,:],0.5,3.0); pkn=peak_row(A,S[None,:])[0]
    return (Mp1*kap*dl+min(a_[0],l_[0]))/(1-gn), (pkn*r0+Mp1*kap*dl+l_[0])/(1-gn), M, gn
def sim(d,x0,ph,jit=None,T=20.0):
    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]), th=np.zeros((1,2)),
                model="sd", b=b, delta=dl, kappa=kap, q0=np.array([0.0]), delay=d, jitter=jit)
    return Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3).run(np.array([x0, 0.0]), T, window=(T/2, T))
r0=0.5
for d in (0.02,0.1):
    bl,ba,M,gn=bnd(d,r0)
    wl=0; wa=0
    for x0 in (-r0,0,r0):
        for ph in (-math.pi/2,0,1.5,3):
            o=sim(d,x0,ph); wl=max(wl,o['xmax_win']); wa=max(wa,o['sdev'][0][0])
    print(f'SD + delay {d} (Erlang-8): limsup {bl:.4f} sim {wl:.4f}; all-time {ba:.4f} < b={b}: {ba<b}; sim {wa:.4f}')
# SD edge jitter: up edges late by J, down edges on time: duty-cycle bias; pulse bound 2b * window sums of |M|
d=0.02
for J in (0.005,0.01):
    bl,ba,M,gn=bnd(d,r0)
    absM=np.abs(M); hh2=2e-4
    Tmin=2*kap*dl/(b+ba)
    pul=2*b*window_sums(absM,hh2,J,Tmin)
    wl=0
    for x0 in (-r0,r0):
        for ph in (-math.pi/2,1.5):
            for jt in (lambda li,c,l,t,k: J if l==0 else 0.0, lambda li,c,l,t,k: 0.0 if l==0 else J):
                o=sim(d,x0,ph,jit=jt); wl=max(wl,o['xmax_win'])
    print(f'SD + delay {d} + edge jitter {J}: pulse part 2b*Sigma_w = {pul:.4f}; limsup {bl+pul/(1-gn):.4f} sim (biased edges) {wl:.4f}; edge order kept: J < T_min={Tmin:.4f}')
