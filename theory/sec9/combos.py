import numpy as np, math, time, sys
from delay_lib import *
from judge import Sim, Link
Delta=0.05
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
pkT=peak_row(A_T,r)[0]
dist=[(np.array([1.0, 0.0]), 0.5, 3.0, -math.pi/2)]
absK=np.abs(K)
which=sys.argv[1]
if which=='clampdelay':
    tau=0.005; d=0.02; r0=0.3
    g=Kd_l1(d); K1=l1(K,hh)
    def Phi(Y,F): return F+g*Y+Y*min(2*window_sums(absK,hh,tau,tau+Delta/Y),K1)
    def fp(F,Y0=None):
        Y=F if Y0 is None else Y0
        for _ in range(500):
            Yn=Phi(Y,F)
            if Yn>100: return None
            if abs(Yn-Y)<1e-12: break
            Y=Yn
        return Y
    Fall=pkT*r0+G*Delta+l1d[0]; Flim=G*Delta+min(amp[0],l1d[0])
    Yall=fp(Fall)
    Yl=Yall
    for _ in range(300): Yl=Phi(Yl,Flim)
    wl=0; wa=0
    for x0 in (-r0,0,r0):
        for ph in (-math.pi/2,0,1.5,3):
            A = np.array([[1.0, -4.0], [0.0, -20.0]])
            lk=Link(S=np.array([[1.0,0]]),s0=np.zeros(1),J=np.array([[0],[20.0]]),th=np.full((1,2),Delta),refractory=tau,mode="clamp",delay=d)
            o=Sim(A,[lk],dist=[(np.array([1.0,0]),0.5,3.0,ph)],n_p=1).run(np.array([x0,0.0]),20.0,window=(10,20))
            wl=max(wl,o['xmax_win']); wa=max(wa,o['sdev'][0][0])
    print(f'clamp {tau} + delay {d} (loop T, r0={r0}): all-time {Yall:.4f} sim {wa:.4f}; limsup {Yl:.4f} sim {wl:.4f}')
if which=='lossjitter':
    d=0.01; J=0.01; Tw=0.5; r0=0.3
    gn,info=erlang_gain(d,8); A,S,Bv,Mp1,M=info
    Bd=np.zeros(A.shape[0]); Bd[0]=1
    a_,l_=sin_resp(A,Bd,S[None,:],0.5,3.0); dl=min(a_[0],l_[0]); da=l_[0]; pkn=peak_row(A,S[None,:])[0]
    gap=int(round(Tw/hh))
    loss=Delta*(spaced_sum_fast(np.clip(M,0,None),gap)+spaced_sum_fast(np.clip(-M,0,None),gap))
    out=[]
    for F in (Mp1*Delta+dl+loss, pkn*r0+Mp1*Delta+da+loss):
        out.append(F/(1-gn-J*Mp1))
    rng=np.random.default_rng(3)
    class Drop:
        def __init__(s,kind,seed=0,tstar=15.0,sg=1): s.kind=kind; s.last={0:-1e9,1:-1e9}; s.rng=np.random.default_rng(seed); s.tstar=tstar; s.sg=sg
        def __call__(s,c,l,t,k):
            if t-s.last[l]<Tw: return False
            if s.kind=='bern': ok=s.rng.random()<0.5
            else:
                u=s.tstar-t-d; i=int(u/hh) if u>=0 else -1
                kv=M[i] if 0<=i<M.shape[0] else 0.0
                ok=(-(1 if l==0 else -1)*kv*s.sg)>0.02
            if ok: s.last[l]=t
            return ok
    jits=[lambda li,c,l,t,k: 0.0, lambda li,c,l,t,k: J if l==0 else 0.0, lambda li,c,l,t,k: 0.0 if l==0 else J,
          (lambda g: (lambda li,c,l,t,k: g.uniform(0,J)))(np.random.default_rng(5))]
    wl=0; wa=0; t0=time.time()
    for x0 in (-r0,r0):
        for jt in jits:
            for dr in (Drop('bern',1),Drop('kern',tstar=15.0,sg=1),Drop('kern',tstar=15.0,sg=-1),Drop('kern',tstar=17.7,sg=1)):
                A0 = np.array([[1.0, -4.0], [0.0, -20.0]])
                lk=Link(S=np.array([[1.0,0]]),s0=np.zeros(1),J=np.array([[0],[20.0]]),th=np.full((1,2),Delta),delay=d,jitter=jt,drop=dr)
                o=Sim(A0,[lk],dist=dist,n_p=1).run(np.array([x0,0.0]),20.0,window=(10,20))
                wl=max(wl,o['xmax_win']); wa=max(wa,o['sdev'][0][0])
    print(f'loss (m=1 per {Tw}s) + delay {d} + jitter {J} (loop T, Erlang-8 nominal, r0={r0}): loss part {loss:.4f}; limsup {out[0]:.4f} sim {wl:.4f}; all-time {out[1]:.4f} sim {wa:.4f} ({time.time()-t0:.0f}s)')
if which=='bothlinks':
    Ds=0.05; Da=0.2; ds=0.01; da_=0.02; Tw=0.5; r0=0.3
    A=np.array([[1,0,1],[20,-20,0],[0,-120,-30]],float)
    Asp=np.array([[1,0,1],[0,-20,0],[0,0,-30]],float)
    Bes=[np.array([0,20.0,0]),np.array([0,0,30.0])]; Rows=np.array([[1.0,0,0],[0,-4.0,0]])
    h2=1e-4
    Ks=[[grid(A,Rows[i],Bes[j],h=h2)[1][:,0,0] for j in range(2)] for i in range(2)]
    Hs=[[H_of(A,Rows[i],Bes[j],h=h2)[1][:,0,0] for j in range(2)] for i in range(2)]
    th=[Ds,Da]; dd=[ds,da_]
    box=np.zeros(2); Gam=np.zeros((2,2)); loss=np.zeros(2)
    for i in range(2):
        for j in range(2):
            Kij=Ks[i][j]; atom=Kij[0]
            box[i]+=th[j]*(abs(atom)+l1(Hs[i][j],h2))
            m=int(round(dd[j]/h2)); Kd=Kij.copy(); Kd[m:]-=Kij[:Kij.shape[0]-m]
            Gam[i,j]=l1(Kd,h2)
        K2=Ks[i][1]; gap=int(round(Tw/h2))
        loss[i]=Da*(spaced_sum_fast(np.clip(K2,0,None),gap)+spaced_sum_fast(np.clip(-K2,0,None),gap))
    dl=np.zeros(2); dall=np.zeros(2)
    for i in range(2):
        a_,l_=sin_resp(A,np.array([1.0,0,0]),Rows[i][None,:],0.5,3.0); dl[i]=min(a_[0],l_[0]); dall[i]=l_[0]
    pk=peak_row(A,Rows)
    rho=max(abs(np.linalg.eigvals(Gam)))
    Yl=np.linalg.solve(np.eye(2)-Gam,box+dl+loss); Ya=np.linalg.solve(np.eye(2)-Gam,pk*r0+box+dall+loss)
    class Drop:
        def __init__(s,kind,seed=0,tstar=15.0,sg=1): s.kind=kind; s.last={0:-1e9,1:-1e9}; s.rng=np.random.default_rng(seed); s.tstar=tstar; s.sg=sg
        def __call__(s,c,l,t,k):
            if t-s.last[l]<Tw: return False
            if s.kind=='bern': ok=s.rng.random()<0.5
            else:
                u=s.tstar-t-da_; i=int(u/h2) if u>=0 else -1
                kv=Ks[0][1][i] if 0<=i<Ks[0][1].shape[0] else 0.0
                ok=(-(1 if l==0 else -1)*kv*s.sg)>0.005
            if ok: s.last[l]=t
            return ok
    wl=0; wa=np.zeros(2); t0=time.time()
    for x0 in (-r0,r0):
        for ph in (-math.pi/2,1.0):
            for dr in (None,Drop('bern',2),Drop('kern',tstar=15.0,sg=1),Drop('kern',tstar=15.0,sg=-1)):
                ls=Link(S=np.array([[1.0,0,0]]),s0=np.zeros(1),J=np.array([[0],[20.0],[0]]),th=np.full((1,2),Ds),delay=ds)
                la=Link(S=np.array([[0,-4.0,0]]),s0=np.zeros(1),J=np.array([[0],[0],[30.0]]),th=np.full((1,2),Da),delay=da_,drop=dr)
                o=Sim(Asp,[ls,la],dist=[(np.array([1.0,0,0]),0.5,3.0,ph)],n_p=1,hsub=1e-3).run(np.array([x0,0,0.0]),20.0,window=(10,20))
                wl=max(wl,o['xmax_win']); wa=np.maximum(wa,[o['sdev'][0][0],o['sdev'][1][0]])
    print(f'both links (sensor delay {ds}, actuator delay {da_} + loss m=1/{Tw}s): Gamma={Gam.round(4).tolist()} rho={rho:.4f}; atoms K21(0)={Ks[1][0][0]:.1f}')
    print(f'   limsup |x| {Yl[0]:.4f} sim {wl:.4f}; all-time |x|,|u_c| {Ya.round(4).tolist()} sim {wa.round(4).tolist()} ({time.time()-t0:.0f}s)')
