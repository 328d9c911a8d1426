import numpy as np, math, time, sys
from bnd import *
from judge import Sim, Link
kap=1.0; dl=float(sys.argv[1]) if len(sys.argv)>1 else 0.05; b=float(sys.argv[2]) if len(sys.argv)>2 else 1.5
A_cl=np.array([[0,1,0],[-1,-0.8,-2],[20,0,-20]],float)
A_sp=np.array([[0,1,0],[-1,-0.8,-2],[0,0,-20]],float)
Be=np.array([0,0,20.0]); Bd=np.array([0,1.0,0]); da,dw=0.4,2.0
print('eig',np.linalg.eigvals(A_cl))
hh=1e-4
rp=np.array([[1.0,0,0]]); rv=np.array([[0,1.0,0]])
def parts(row):
    _,H=H_of(A_cl,row,Be,h=hh); H=H[:,0,0]
    return H
H=parts(rp); H1=np.gradient(H,hh); H2=np.gradient(H1,hh)
n0=l1(H,hh); n1=l1(H1,hh); n2=l1(H2,hh); h0=abs(H[0])
Hv=parts(rv)
ampp,l1p=sin_resp(A_cl,Bd,rp,da,dw); ampv,l1v=sin_resp(A_cl,Bd,rv,da,dw)
box_p=kap*dl*n0; box_v=kap*dl*l1(Hv,hh)
Yl=box_p+ampp[0]; D=box_v+ampv[0]
print(f'|H|1={n0:.4f} |H\'|1={n1:.4f} |H\'\'|1={n2:.4f} H(0)={h0:.2e}; box limsup {Yl:.4f}, D (limsup|v|) {D:.4f}')
hw=kap*dl  # half width of E = kappa q
Y=Yl
for it in range(100):
    if Y>=b: print('Y >= b'); break
    P=2*kap*dl/(b-Y)
    G=D*P*P/12
    tri=(hw*P/4)*(n1+P*n2)+G*(n0+P*n1)+hw*P*(h0+n1)
    spike=min(tri,box_p)
    Yn=spike+ampp[0]
    if abs(Yn-Y)<1e-12: break
    Y=Yn
print(f'triangle-refined limsup {Y:.4f} (spike part {spike:.4f} vs box {box_p:.4f}; P={P:.4f})')
def sim(x0,ph,T=30.0,z0=1.0):
    link = Link(S=np.array([[1.0,0,0]]), s0=np.zeros(1), J=np.array([[0],[0],[20.0]]), th=np.zeros((1,2)),
                model="sd", b=b, delta=dl, kappa=kap, q0=np.array([0.0]), z0=np.array([z0]))
    s=Sim(A_sp, [link], dist=[(Bd, da, dw, ph)], n_p=1, hsub=2e-3)
    return s.run(np.array([x0,0,0]), T, window=(15, T))
wl=0; sw=0
for x0 in (-0.5,0,0.5):
    for ph in (0,1.0,2.0,3.0,4.0,5.0):
        o=sim(x0,ph); wl=max(wl,o['xmax_win']); sw=max(sw,o['switches'][0]/30)
print(f'sim late max {wl:.4f} (steady sinusoid part {ampp[0]:.4f}); switches/s {sw:.1f}')
