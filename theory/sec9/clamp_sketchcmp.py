import numpy as np, math
from bnd import *
from loops import A_T, Be_T
Delta=0.05
r=np.array([[1.0,0.0]]); hh=1e-4
_,K=grid(A_T,r,Be_T,h=hh); K=K[:,0,0]; absK=np.abs(K); K1=l1(K,hh)
_,H=H_of(A_T,r,Be_T,h=hh); G=l1(H[:,0,0],hh)
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
def fp(F,tau,mult):
    Y=F
    for _ in range(2000):
        Yn=F+Y*min(mult*window_sums(absK,hh,tau,tau+Delta/Y),K1)
        if Yn>1e3: return math.inf
        if abs(Yn-Y)<1e-12: return Yn
        Y=Yn
    return Y
for dist,name in ((l1d[0],'L1'),(amp[0],'exact')):
    print(name, [ (tau, round(fp(G*Delta+dist,tau,1),4), round(fp(G*Delta+dist,tau,2),4)) for tau in (0.005,0.01,0.02)])
