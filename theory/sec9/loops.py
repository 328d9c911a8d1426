import numpy as np, math
from judge import Sim, Link, kernel, l1

def loopT(Delta=0.05, x0=0.0, **lk):
    A = np.array([[1.0, -4.0], [0.0, -20.0]])
    link = Link(S=np.array([[1.0, 0.0]]), s0=np.zeros(1), J=np.array([[0.0], [20.0]]),
                th=np.full((1, 2), Delta), **lk)
    dist = [(np.array([1.0, 0.0]), 0.5, 3.0, -math.pi / 2)]
    return Sim(A, [link], dist=dist, n_p=1)

A_T = np.array([[1.0, -4.0], [20.0, -20.0]])   # continuous closed loop
Be_T = np.array([0.0, 20.0])
