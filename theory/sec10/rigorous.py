import numpy as np, time
from spikecert.certify.kernels import l1_parts, semigroup_bounds
A = np.array([[-3.5, 1.5], [0.0, -20.0]]); J = np.array([[0.0], [20.0]]); S = np.array([[1.0, 0.0]]); Bw = np.array([[1.0],[0.0]])
p, n = l1_parts(A, J, S); print("gamma (rigorous)", p + n, " 3/7 =", 3/7)
p, n = l1_parts(A, -J, S @ A); D = S @ (-J); print("eta (rigorous TV)", p + n + abs(D), "pos", p + max(D[0,0],0), "neg", n + max(-D[0,0],0))
p, n = l1_parts(A, Bw, S); print("nu/W (rigorous)", p + n)
for lam in [1.0, 1.5, 1.8]:
    p, n = l1_parts(A + lam*np.eye(2), J, S); print("Gamma_lambda", lam, p + n, "exact", 30/((3.5-lam)*(20-lam)))
    print("   semigroup c for rate", lam, [c for c, s in semigroup_bounds(A, S, rates=[lam]) if abs(s - lam) < 1e-12])
# verified fixed point for rings of N agents: super-solution check in rounded-up arithmetic
gam = float((l1_parts(A, J, S)[0] + l1_parts(A, J, S)[1])[0, 0])
eta = float(sum(x[0,0] for x in l1_parts(A, -J, S @ A)))
nu = float(sum(x[0,0] for x in l1_parts(A, Bw, S))) * 0.3
for N in [6, 100, 1000, 100000]:
    t0 = time.time()
    src = (np.arange(N) - 1) % N                     # Gamma: row k has gam at column k-1 (sparse)
    beta = np.full(N, eta * 0.05 + nu)
    y = beta.copy()
    for it in range(200):                            # Jacobi / Neumann iteration y <- Gamma y + beta
        y_new = gam * y[src] + beta
        if np.max(np.abs(y_new - y)) <= 1e-13 * np.max(y_new): y = y_new; break
        y = y_new
    y_hat = y * (1 + 1e-9)                           # inflate, then verify y_hat >= Gamma y_hat + beta (rounded up)
    lhs = np.nextafter(np.nextafter(gam * y_hat[src], np.inf) + beta, np.inf)
    ok = bool(np.all(lhs <= y_hat))
    ratio = float(np.max(np.nextafter(gam * y_hat[src], np.inf) / y_hat))
    print(f"N={N}: iterations {it}, verified super-solution {ok}, rho(Gamma) <= max (Gamma y)/y = {ratio:.6f}, bound {y_hat.max():.5f}, {time.time()-t0:.4f} s")
