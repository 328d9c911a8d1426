import numpy as np
from rings import ring
from net import compositional, monolithic, sinusoid_steady
from sound_generic import soundness
net = ring(6)
c = compositional(net, npts=60001); m = monolithic(net, npts=60001)
amp_local = 0.3 / abs(2j + 3.5)
print("local exact amplitude %.5f vs L1 %.5f" % (amp_local, 0.3/3.5))
print("comp limsup with local exact sinusoid: %.4f" % ((c["Eta"].max()*0.05 + amp_local) / (1 - 3/7)))
print("hybrid: comp spike part %.4f + exact network sinusoid %.4f = %.4f" % (c["perf_spike"].max(), m["noise_sin"].max(), (c["perf_spike"] + m["noise_sin"]).max()))
# per-link shares of agent 0's bound
G = m["G"][0] * 0.05; print("mono: agent 0 spike part per link (own, upstream 1..5):", np.round(G, 5), "shares", np.round(G / G.sum(), 3))
coef = (c["Gp"] @ np.linalg.solve(np.eye(6) - c["Gamma"], c["Eta"]) + c["Ep"])[0] * 0.05
order = [(0 - d) % 6 for d in range(6)]
print("comp: agent 0 per link (own, upstream 1..5):", np.round(coef[order], 5), "shares", np.round(coef[order] / coef.sum(), 3))
# asymmetric thresholds and potentials: soundness of the all-time boxes
net2 = ring(6, th=(0.08, 0.02))
w = soundness(net2, 4, np.random.default_rng(9), T=20.0, late=10.0, label="asym")
print("asymmetric thresholds worst", {k: round(float(v), 3) for k, v in w.items()})
