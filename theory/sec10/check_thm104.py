import numpy as np
from nbhd import random_net
from net import compositional, monolithic
for seed in range(6):
    net, _ = random_net(seed)
    c = compositional(net, npts=40001); m = monolithic(net, npts=40001)
    coef = c["Gp"] @ np.linalg.solve(np.eye(len(c["sigs"])) - c["Gamma"], c["Eta"]) + c["Ep"]
    noise_c = c["perf"] - coef @ c["half"]
    print(seed, "min over (agent, link) of comp coef - mono G: %.2e" % (coef - m["G"]).min(),
          " noise comp-mono min %.2e" % (noise_c - m["noise_l1"]).min(),
          " max coef ratio %.1f" % np.nanmax(np.where(m["G"] > 1e-9, coef / np.maximum(m["G"], 1e-300), np.nan)))
