import numpy as np
from nbhd import random_net
from net import compositional, monolithic
net, _ = random_net(2)
for npts in [40001, 200001]:
    c = compositional(net, npts=npts); m = monolithic(net, npts=npts)
    coef = c["Gp"] @ np.linalg.solve(np.eye(len(c["sigs"])) - c["Gamma"], c["Eta"]) + c["Ep"]
    d = coef - m["G"]; i = np.unravel_index(d.argmin(), d.shape)
    print(npts, "min diff %.3e at" % d.min(), i, "mono %.6f comp %.6f" % (m["G"][i], coef[i]))
