import numpy as np, sys, time
from nbhd import random_net
from sound_generic import soundness
t0 = time.time()
W = {}
for seed in [int(s) for s in sys.argv[1:]]:
    net, _ = random_net(seed)
    w = soundness(net, 4, np.random.default_rng(100 + seed), label=f"seed{seed}", T=25.0, late=12.0)
    print("seed", seed, {k: round(float(v), 3) for k, v in w.items()}, round(time.time()-t0, 1), flush=True)
