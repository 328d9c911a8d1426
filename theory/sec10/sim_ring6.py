import numpy as np, time
from rings import ring
from sim import Sim
net = ring(6)
t0 = time.time()
s = Sim(net, noise="sin", h=2e-3)
print("cond V", s.cond)
r = s.run(np.zeros(12), T=60.0, late=40.0, record_E=True)
print("time", time.time()-t0)
print("late max |x_k|", r["peak_late"], "max", r["peak_late"].max())
print("all-time max", r["peak_all"].max())
print("spikes/s per link (late avg over whole run)", r["counts"].sum(1)/60)
print("E range", r["Emin"], r["Emax"])
print("min isi", r["isi"].min(), "sig peak", r["sig_peak"].max())
