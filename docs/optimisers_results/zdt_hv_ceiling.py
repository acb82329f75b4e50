import numpy as np
from scipy.optimize import minimize
from rpsp.optimize import hypervolume
from rpsp.optimize.problems import ZDT1, ZDT2
r = np.array([1.1, 1.1])
for P in (ZDT1(30), ZDT2(30)):
    h = P._h; true = P.true_hypervolume()
    def neg(x):
        x = np.sort(np.clip(x, 0, 1)); nxt = np.append(x[1:], r[0])
        return -np.sum((nxt - x) * (r[1] - h(x)))
    best = None
    for mu in (100,):
        x0 = np.linspace(0, 1, mu)
        res = minimize(neg, x0, bounds=[(0, 1)] * mu, method="L-BFGS-B", options={"maxiter": 20000, "maxfun": 10**6})
        x = np.sort(res.x); F = np.column_stack([x, h(x)])
        print(type(P).__name__, mu, "even", round(hypervolume(np.column_stack([x0, h(x0)]), r) / true, 5),
              "optimised", round(hypervolume(F, r) / true, 5), "x0", round(x[0], 4), "x_last", round(x[-1], 4))
