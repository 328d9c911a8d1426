import numpy as np, math, time, sys
exec(open('loss_check.py').read().split("Tw=1.0;")[0])
Tw=1.0
def mk(drop=None, T=60.0, x0=(0.3,0,0)):
    link=Link(S=np.array([[1.0,0,0]]),s0=np.zeros(1),J=np.array([[0],[0],[lam]],float),th=np.full((1,2),Delta),drop=drop)
    s=Sim(A_sp,[link],dist=[(np.array([0,1.0,0]),0.3,2.0,0.0)],n_p=1,hsub=5e-3)
    return s
# record spikes of the ideal run
spikes={0:[],1:[]}
def rec(c,l,t,k):
    spikes[l].append(t); return False
tstar=50.0
s=mk(rec); o=s.run(np.array([0.3,0,0.0]),tstar)
p_ideal=o['Z'][0]
def Kat(u):
    i=int(round(u/hh)); return K[i] if 0<=i<K.shape[0] else 0.0
best=None
for sgn in (1,-1):
    plan={}
    tot=0
    for l in (0,1):
        ts=np.array(spikes[l]); sig=1 if l==0 else -1
        w=np.array([-sig*Delta*Kat(tstar-t)*sgn for t in ts])   # change of p(t*) by dropping
        # weighted interval scheduling, m=1, consecutive >= Tw
        n=len(ts); bestv=np.zeros(n+1); choice=[None]*(n+1)
        import bisect
        for k in range(n):
            p=bisect.bisect_right(ts,ts[k]-Tw)
            take=max(w[k],0)+bestv[p]
            if take>bestv[k]: bestv[k+1]=take; choice[k+1]=(k,p)
            else: bestv[k+1]=bestv[k]; choice[k+1]=choice[k] if False else ('skip',k)
        # backtrack
        sel=[]; k=n
        while k>0:
            if bestv[k]==bestv[k-1]: k-=1; continue
            sel.append(ts[k-1]); k=bisect.bisect_right(ts,ts[k-1]-Tw)
        plan[l]=sorted(sel); tot+=bestv[n]
    # rerun dropping the spike nearest each planned time (online, window constraint enforced)
    used={0:[],1:[]}
    def drop(c,l,t,k,plan=plan):
        for tp in plan[l]:
            if abs(t-tp)<0.02 and (not used[l] or t-used[l][-1]>=Tw):
                used[l].append(t); return True
        return False
    o2=mk(drop).run(np.array([0.3,0,0.0]),tstar)
    dev=sgn*(o2['Z'][0]-p_ideal)
    print(f'sign {sgn}: open-loop DP on the realised trains {tot:.4f}; closed-loop change of p(t*) {dev:.4f}; drops {len(used[0])}+{len(used[1])}')
print('DP bound over all point sets (m=1)', Delta*spaced_sum_fast(Km,int(round(Tw/hh)))+Delta*spaced_sum_fast(Kp,int(round(Tw/hh))))
