import numpy as np, math
from delay_lib import *
# Lipschitz cover of [0, D]: a center d_c with nominal P_c certifies every constant delay d with
# Gamma_c + |d - d_c| (|M(0)| + |M'|_1) < 1.  Window kernel (P = 1) at d_c = 0 first.
G0=G
reach=(1-1e-3)/G0   # d_c = 0, Gamma = 0
print('window kernel centred at 0 covers [0, %.4f]' % reach)
for n in (8,16):
    covered=reach; step=0.002
    while True:
        # next center: largest d_c such that its interval reaches back to 'covered'
        best=None
        for dc in np.arange(covered+step, covered+0.2, step):
            gn,info=erlang_gain(dc,n)
            if not gn<1: break
            A,S,Bv,Mp1,M=info
            L=abs(M[0])+Mp1
            rad=(1-1e-3-gn)/L
            if dc-rad<=covered: best=(dc,dc+rad,gn,L)
            else: break
        if best is None: break
        covered=best[1]
    print(f'Erlang-{n} centres: certified margin (every constant delay in [0, D] closes) D = {covered:.4f}')
