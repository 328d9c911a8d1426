import numpy as np, math
from judge import Sim, Link
def loop(tau, dconst=None, Delta=0.05, mode="clamp"):
    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), refractory=tau, mode=mode)
    if dconst is None:
        return Sim(A, [link], dist=[(np.array([1.0, 0.0]), 0.5, 3.0, -math.pi / 2)], n_p=1, hsub=2e-3)
    return Sim(A, [link], const=np.array([dconst, 0.0]), n_p=1, hsub=2e-3)
for tau, dc, x0s in ((0.05, 0.5, (2.0, 2.2, 2.58)), (0.02, None, (6.0, 8.0, 10.0, 12.0))):
    for x0 in x0s:
        o = loop(tau, dc).run(np.array([x0, 0.0]), 15.0, window=(10, 15))
        print('tau', tau, 'd', dc, 'x0', x0, 'escaped', o['escaped'], 't_end', round(o['t_end'],2), 'late max', o['xmax_win'])
