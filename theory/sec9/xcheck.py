# cross-check judge vs solve_ivp (rtol 1e-11) on loop T, ideal link: spike counts and final state
import numpy as np, math
from scipy.integrate import solve_ivp
from loops import *
Delta=0.05
def ref(x0,T):
    X=np.array([x0,0.0]); xi=np.zeros(2); t=0; n=[0,0]
    def f(t,z):
        x,xf,x1,x2=z
        d=0.5*math.sin(3*t)
        return [x-4*xf+d, -20*xf, max(x,0), max(-x,0)]
    z=np.array([x0,0,0,0.0])
    while t<T:
        ev1=lambda t,z: z[2]-Delta; ev1.terminal=True; ev1.direction=1
        ev2=lambda t,z: z[3]-Delta; ev2.terminal=True; ev2.direction=1
        s=solve_ivp(f,(t,T),z,rtol=1e-12,atol=1e-14,events=[ev1,ev2],max_step=1e-3,method='DOP853')
        t=s.t[-1]; z=s.y[:,-1].copy()
        if s.status==1:
            if len(s.t_events[0]): z[2]=0; z[1]+=20*Delta; n[0]+=1
            if len(s.t_events[1]): z[3]=0; z[1]-=20*Delta; n[1]+=1
    return n,z
for x0 in (1.0,-0.5):
    n,z=ref(x0,5.0)
    o=loopT().run(np.array([x0,0.0]),5.0)
    print(n, o['counts'][0], z[:2], o['Z'][:2])
