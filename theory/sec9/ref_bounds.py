import numpy as np, math
from bnd import *
from loops import A_T, Be_T
Delta=0.05
r=np.array([[1.0,0.0]])
h,K=grid(A_T,r,Be_T,h=1e-4)
K=K[:,0,0]
h2,H=H_of(A_T,r,Be_T,h=1e-4); H=H[:,0,0]
G=l1(H,h)
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
print('G_E',G,'|K|1',l1(K,h),'dist amp',amp,'dist L1',l1d, 'sup|K|',abs(K).max())
pk=peak_row(A_T,r)
print('peak',pk)
absK=np.abs(K)
def clamp_fp(F, tau, two=True, iters=200):
    Y=F
    for _ in range(iters):
        S=window_sums(absK,h,tau,tau+Delta/Y)
        mult = 2 if two else 1
        Ynew=F+Y*min(mult*S, l1(K,h))
        if Ynew>1e3: return math.inf, S
        if abs(Ynew-Y)<1e-10: return Ynew,S
        Y=Ynew
    return Y,S
Y0lim=min(amp[0],l1d[0])
for tau in (0.005,0.01,0.02,0.05):
    for two in (False,True):
        Y,S=clamp_fp(Y0lim+Delta*G,tau,two)
        print('tau',tau,'two' if two else 'one','limsup-fixed point',Y,'S',S)
