import numpy as np, math, time, sys
from delay_lib import *
from judge import Sim, Link
Delta=0.05
amp,l1d=sin_resp(A_T,np.array([1.0,0]),r,0.5,3.0)
pk=peak_row(A_T,r)[0]
def nominal_dist(A,S):
    Bd=np.zeros(A.shape[0]); Bd[0]=1.0
    a_,l_=sin_resp(A,Bd,S[None,:],0.5,3.0)
    return min(a_[0],l_[0]), l_[0], peak_row(A,S[None,:])[0]
def bounds(d, r0):
    out={}
    # window kernel (undelayed nominal)
    g=Kd_l1(d)
    if g<1:
        Flim=G*Delta+min(amp[0],l1d[0]); Fall=pk*r0+G*Delta+l1d[0]
        out['window']=(Flim/(1-g),Fall/(1-g),g)
    for n in (1,2,4,8,16):
        gn,info=erlang_gain(d,n)
        if gn<1:
            A,S,Bv,Mp1,M=info
            dl,da,pkn=nominal_dist(A,S)
            Flim=Mp1*Delta+dl; Fall=pkn*r0+Mp1*Delta+da
            out[f'erlang{n}']=(Flim/(1-gn),Fall/(1-gn),gn)
    return out
def sim(d,x0,ph,T=30.0):
    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), delay=d)
    s=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3)
    return s.run(np.array([x0, 0.0]), T, window=(2*T/3, T))
r0=0.5
for d in [float(x) for x in sys.argv[1].split(',')]:
    B=bounds(d,r0)
    best_l=min((v[0],k) for k,v in B.items()) if B else (math.inf,'none')
    best_a=min((v[1],k) for k,v in B.items()) if B else (math.inf,'none')
    wl=0; wa=0; esc=False; isi=np.inf
    t0=time.time()
    for x0 in (-r0,0.0,r0):
        for ph in (-math.pi/2,0.0,1.5,3.0):
            o=sim(d,x0,ph)
            esc|=o['escaped'] or o['xmax_win']>100
            wl=max(wl,o['xmax_win']); wa=max(wa,o['sdev'][0][0]); isi=min(isi,o['isi'][0].min())
    print(f"d={d}: window-kernel {B.get('window',('-','-','-'))[0] if 'window' in B else 'refused'}; best limsup {best_l[0]:.4f} ({best_l[1]}), sim late {wl:.4f}{' ESCAPES' if esc else ''}; "
          f"all-time best {best_a[0]:.4f} ({best_a[1]}) sim {wa:.4f}; dwell Delta/Y {Delta/best_a[0] if math.isfinite(best_a[0]) else 0:.4f} sim {isi:.4f} ({time.time()-t0:.0f}s)")
    sys.stdout.flush()
