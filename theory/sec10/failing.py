import numpy as np, time
from rings import ring
from net import monolithic, compositional
from sim import Sim
from sound_generic import soundness
t0=time.time()
# (a) positive ring 6 at rho = 1.01: unstable
net = ring(6, b=1.01*3.5)
A = net.matrices()[0]
print("rho 1.01 positive ring: max Re eig", max(np.linalg.eigvals(A).real))
c = compositional(net, npts=40001); print(" comp rho", c["rho"], "-> no certificate")
s = Sim(net, noise="sin")
r = s.run(np.zeros(12), 150.0, late=0.0, rec_every=5000)
for t, x in r["trace"]: print("  t=%.0f max|x|=%.3f" % (t, np.abs(x).max()))
print(" rates/link", r["counts"].sum(1)/150, time.time()-t0)
# (a') just inside: rho = 0.99
net = ring(6, b=0.99*3.5)
m = monolithic(net, npts=60001); c = compositional(net, npts=60001)
print("rho 0.99: comp bound %.3f  mono %.3f (sin %.3f)" % (c["perf"].max(), (m["spike"]+m["noise_l1"]).max(), (m["spike"]+m["noise_sin"]).max()),
      "max Re eig", max(np.linalg.eigvals(m["A"]).real))
s = Sim(net, noise="sin"); r = s.run(np.zeros(12), 300.0, late=200.0)
print("  sin noise sim late max %.4f" % r["peak_late"].max())
s = Sim(net, noise="bang", switch=[([0.0],[1.0])]*6); r = s.run(np.zeros(12), 600.0, late=500.0)
print("  const +W noise sim late max %.4f (L1 noise part of the bound %.3f)" % (r["peak_late"].max(), m["noise_l1"].max()), time.time()-t0)
# (b) negative ring 3 at rho(Gamma) = 1.2: compositional fails, monolithic certifies
net = ring(3, b=1.2*3.5, sign=[-1]*3)
m = monolithic(net, npts=60001); c = compositional(net, npts=60001)
print("negative ring N=3 rho(Gamma) %.3f: max Re eig %.4f; mono limsup %.4f (spike %.4f)" % (c["rho"], max(np.linalg.eigvals(m["A"]).real), (m["spike"]+m["noise_l1"]).max(), m["spike"].max()))
w = soundness(net, 6, np.random.default_rng(7), T=30.0, late=15.0, label="neg3")
print(" worst", {k: round(float(v), 3) for k, v in w.items()}, time.time()-t0)
