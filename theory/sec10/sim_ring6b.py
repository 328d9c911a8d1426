import numpy as np, time
from rings import ring
from sim import Sim
net = ring(6)
s = Sim(net, noise="sin", h=2e-3)
t0=time.time()
r = s.run(np.zeros(12), T=300.0, late=20.0, rec_every=50)
print("time", time.time()-t0)
tr = r["trace"]
ts = np.array([a for a,_ in tr]); X = np.array([b for _,b in tr])
for a,b in [(20,60),(60,100),(100,200),(200,300),(9,10),(90,100)]:
    m = (ts>=a)&(ts<=b); print((a,b), np.abs(X[m]).max(axis=0).round(4), np.abs(X[m]).max().round(4))
print("rates", (r["counts"].sum(1)/300).round(3), "late max", r["peak_late"].max())
