import numpy as np, time
from rings import ring
from net import monolithic, compositional
t0=time.time()
net = ring(6)
c = compositional(net)
print("Gamma rho", c["rho"], "3/7=", 3/7)
print("eta (own link TV)", c["Eta"].max(), " per 0.05:", c["Eta"].max()*0.05, "nu", c["Nu"])
print("comp perf", c["perf"], "spike part", c["perf_spike"])
m = monolithic(net)
print("mono spike part", m["spike"])
print("mono + L1 noise", m["spike"] + m["noise_l1"], "noise l1", m["noise_l1"])
print("mono + exact sin", m["spike"] + m["noise_sin"], "noise sin exact", m["noise_sin"], "per-ch sum", m["noise_sin_perch"])
print("G row 0", m["G"][0])
print(time.time()-t0)
