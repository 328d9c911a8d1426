import numpy as np, time
from rings import ring
from sim import Sim
net = ring(100)
t0 = time.time()
s = Sim(net, noise="sin", h=2e-3)
print("setup", time.time()-t0, "cond", s.cond)
r = s.run(np.zeros(200), T=40.0, late=20.0)
print("time", time.time()-t0)
print("late max", r["peak_late"].max(), "all", r["peak_all"].max())
rates = r["counts"].sum(1)/40
print("rates per link min/median/max", rates.min(), np.median(rates), rates.max(), "min isi", r["isi"].min())
