import numpy as np, math
from bnd import *
from scipy.linalg import expm
from scipy.optimize import brentq
from loops import A_T, Be_T
r=np.array([[1.0,0.0]])
hh=2e-4
_,K=grid(A_T,r,Be_T,h=hh,span=60); K=K[:,0,0]
_,H=H_of(A_T,r,Be_T,h=hh,span=60); H=H[:,0,0]
G=abs(K[0])+hh*np.abs(H).sum()
def Kd_l1(d):
    m=int(round(d/hh))
    Kd=K.copy(); Kd[m:]-=K[:K.shape[0]-m]
    return l1(Kd,hh)
print('G_E',G,'small-gain margin 1/G',1/G)
ds=np.linspace(0.01,0.3,30)
print('d, |K_d|_1, d*G:')
for d in (0.05,0.1,0.15,0.2,0.25):
    print(f'  {d}: {Kd_l1(d):.4f} {d*G:.4f}')
dm=brentq(lambda d: Kd_l1(d)-1,0.05,0.29,xtol=1e-5)
print('window-kernel margin (|K_d|_1 = 1):',dm)
# true DDE margin of the continuous delayed loop: (s-1)(s+20)+80 e^{-sd}=0
w2=(-401+math.sqrt(401**2+4*6000))/2; w=math.sqrt(w2)
ph=(math.pi-math.atan(w))+math.atan(w/20)
print('DDE margin', (math.pi-ph)/w, 'crossover omega',w)
# Erlang nominal: n lags of time constant d/n
def erlang_gain(d,n,h=2e-4,span=60):
    lam=n/d
    # nominal loop states: x, q1..qn, xf
    N=2+n
    A=np.zeros((N,N))
    A[0,0]=1; A[0,N-1]=-4
    A[1,0]=lam; A[1,1]=-lam
    for k in range(2,n+1):
        A[k,k-1]=lam; A[k,k]=-lam
    A[N-1,n]=20; A[N-1,N-1]=-20
    if max(np.linalg.eigvals(A).real)>=0: return math.inf, None
    Bv=np.zeros(N); Bv[N-1]=20
    S=np.zeros(N); S[0]=1
    # M: v -> s ; M*p: extra chain copy driven by u, output as v
    NA=N+n
    A2=np.zeros((NA,NA)); A2[:N,:N]=A
    A2[N,N]=-lam
    for k in range(1,n):
        A2[N+k,N+k-1]=lam; A2[N+k,N+k]=-lam
    A2[:N,N+n-1]+=Bv*1.0  # chain output c_p q = q_n(copy) injected as v
    B2=np.zeros(NA); B2[N]=lam
    S2=np.zeros(NA); S2[0]=1
    T=span/ (-max(np.linalg.eigvals(A).real))
    _,M=grid(A,S,Bv,T=T,h=h); M=M[:,0,0]
    _,Mp=grid(A2,S2,B2,T=T,h=h); Mp=Mp[:,0,0]
    m=int(round(d/h))
    comb=-Mp.copy(); comb[m:]+=M[:M.shape[0]-m]
    _,Mprime=H_of(A,S,Bv,T=T,h=h)
    return l1(comb,h), (A,S,Bv,l1(Mprime[:,0,0],h),M)
for n in (1,2,4,8,16):
    def f(d):
        g,_=erlang_gain(d,n); return g-1
    try:
        dmn=brentq(f,0.05,0.29,xtol=1e-4)
    except ValueError:
        dmn=float('nan')
    print(f'Erlang n={n}: margin {dmn:.4f}', ' gain at d=0.1:', round(erlang_gain(0.1,n)[0],4), 'nominal |M\'|_1 at 0.1:', round(erlang_gain(0.1,n)[1][3],4))
