import json, sys, time
# Usage: [PROBS=zdt1,zdt2] python zdt_budget_curve.py mogeo|mopso '[[population, evaluations], ...]'  (seeds 0-2; one JSON line per run)
import numpy as np
from rpsp.optimize import run_optimizer, hypervolume
from rpsp.optimize.problems import ZDT1, ZDT2
algo = sys.argv[1]
grid = json.loads(sys.argv[2])  # list of [pop, evals]
seeds = [0, 1, 2]
import os
PROBS = os.environ.get("PROBS", "zdt1,zdt2").split(",")
for pname, P in [(n, {"zdt1": ZDT1, "zdt2": ZDT2}[n]) for n in PROBS]:
    p = P(30); hv_true = p.true_hypervolume()
    for pop, ev in grid:
        for s in seeds:
            t0 = time.perf_counter(); c0 = time.process_time()
            r = run_optimizer(algo, p, pop, max_evaluations=ev, seed=s)
            frac = hypervolume(r.F, p.hv_ref) / hv_true
            h = np.array([(e, v / hv_true) for e, v in r.history])
            peak = h[:, 1].max(); first = h[h[:, 1] >= 0.98, 0]
            g = 1 + 9 * r.X[:, 1:].sum(1) / 29
            print(json.dumps({"algo": algo, "problem": pname, "pop": pop, "evals": ev, "seed": s,
                              "frac": round(frac, 5), "peak": round(float(peak), 5),
                              "peak_at": int(h[h[:, 1].argmax(), 0]),
                              "first98": int(first[0]) if len(first) else None, "n": len(r.F),
                              "g_mean": round(float(g.mean()), 4),
                              "cpu_s": round(time.process_time() - c0, 2)}), flush=True)
