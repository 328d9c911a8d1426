import numpy as np
from net import Agent, Link, Network

def ring(N, a=3.5, b=1.5, af=20.0, amp=0.3, om=2.0, th=(0.05, 0.05), sign=None):
    """Agent k: x' = -a x + b z + w_k, z' = -af z + af s_s (decoding x_{k-1}); w_k = amp sin(om t + k)."""
    agents = []
    for k in range(N):
        bk = b if sign is None else b * sign[k]
        A = np.array([[-a, bk], [0.0, -af]])
        agents.append(Agent(A=A, ports=[np.array([0.0, af])], signals=[np.array([1.0, 0.0])],
                            Bw=np.array([[1.0], [0.0]]), perf=np.array([[1.0, 0.0]]), name=f"a{k}"))
    links = [Link(src=(k - 1) % N, sig=0, dst=k, port=0, th=th) for k in range(N)]
    # sin(om t + k) = cos(om t + k - pi/2)
    sins = [(amp, om, k - np.pi / 2) for k in range(N)]
    return Network(agents, links, W=np.full(N, amp), sins=sins)
