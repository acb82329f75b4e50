import numpy as np
from rpsp.optimize import run_optimizer, hypervolume
from rpsp.optimize.problems import ZDT1, ZDT2
for name, P, pop, ev in (("mopso", ZDT2, 100, 100000), ("mogeo", ZDT2, 100, 20000), ("mopso", ZDT1, 100, 100000)):
    p = P(30); r = run_optimizer(name, p, pop, max_evaluations=ev, seed=0)
    f1 = np.sort(r.F[:, 0]); proj = np.column_stack([f1, p._h(f1)])
    print(name, type(p).__name__, "HV", round(hypervolume(r.F, p.hv_ref)/p.true_hypervolume(), 4),
          "HV projected to g=1", round(hypervolume(proj, p.hv_ref)/p.true_hypervolume(), 4),
          "f1 range", round(f1[0], 4), round(f1[-1], 4), "max gap", round(np.diff(f1).max(), 4), "n", len(f1))
