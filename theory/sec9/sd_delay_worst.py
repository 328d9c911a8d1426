import numpy as np, math
exec(open('sd_delay.py').read().split("r0=0.5")[0])
from judge import Sim, Link
d=0.1; r0=0.5
bl,ba,M,gn=bnd(d,r0)
worst=(0,None)
for x0 in (-r0,r0):
    for ph in np.linspace(0,2*math.pi,12,endpoint=False):
        for z0 in (1.0,-1.0):
            A = np.array([[1.0, -4.0], [0.0, -20.0]])
            link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]), th=np.zeros((1,2)),
                model="sd", b=b, delta=dl, kappa=kap, q0=np.array([0.0]), z0=np.array([z0]), delay=d)
            o=Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, ph)], n_p=1, hsub=2e-3).run(np.array([x0, 0.0]), 6.0)
            if o['sdev'][0][0]>worst[0]: worst=(o['sdev'][0][0],(x0,ph,z0))
print('bound',ba,'worst',worst)
absM=np.abs(M); h2=2e-4; w=int(round(d/h2))
c=np.concatenate([[0],np.cumsum(absM)*h2]); W1=max(c[w:]-c[:-w])
print('initial line level term b*max window int|M| =',b*W1,'-> all-time bound',ba+b*W1/(1-gn))
