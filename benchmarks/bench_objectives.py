"""Benchmark of the objectives: wall time per design at each preset, λ_pt throughput, a 30×30 sweep.

Usage: python benchmarks/bench_objectives.py [--presets coarse,standard,fine] [--sweep 30] [--no-sweep] [--repeat 3]
Run single-threaded (OMP_NUM_THREADS=1); per-design times are wall seconds, best of --repeat runs.
Targets (issue 4): standard ≤ 0.5 s/design, coarse ≤ 30 ms, λ_pt ≥ 200,000 poses/s, 30×30 coarse sweep ≤ 60 s.
"""

from __future__ import annotations

import argparse
import math
import os
import time


from rpsp.dynamics import leg_power_tensor
from rpsp.model import TABLE_I_DESIGNS, make_model
from rpsp.objectives import evaluate_design, feasible_set, maximise_power, sweep


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default="coarse,standard")
    ap.add_argument("--sweep", type=int, default=30)
    ap.add_argument("--no-sweep", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="timings are the best of this many runs")
    args = ap.parse_args()
    print(f"cores: {os.cpu_count()}")
    print("\n| design | preset | KCI | cells | evaluated poses | wall s | feasible set s | boundary supersampling + λ_pt s |")
    print("|---|---|---|---|---|---|---|---|")
    for preset in args.presets.split(","):
        for name, (a, al) in TABLE_I_DESIGNS.items():
            for params, lab in ((None, "0.05"), ({"kci_min": 0.0}, "off")):
                m = make_model(a, al, params=params)
                evaluate_design(m, "coarse")  # warm-up
                t_ws = dt = math.inf
                for _ in range(args.repeat):
                    t = time.perf_counter()
                    feasible_set(m, preset)
                    t_ws = min(t_ws, time.perf_counter() - t)
                    t = time.perf_counter()
                    e = evaluate_design(m, preset)
                    dt = min(dt, time.perf_counter() - t)
                print(f"| {name} | {preset} | {lab} | {e.n_feasible} | {e.n_evaluated} | {dt:.3f} | {t_ws:.3f} | "
                      f"{max(dt - t_ws, 0):.3f} |", flush=True)
    # λ_pt throughput, single-threaded, on feasible cells
    m = make_model(0.83, 0.46, params={"kci_min": 0.0})
    q = feasible_set(m, "standard").feasible_poses()
    t_S = t_M = math.inf
    for _ in range(args.repeat):
        t = time.perf_counter()
        S = leg_power_tensor(m, q)
        t_S = min(t_S, time.perf_counter() - t)
        t = time.perf_counter()
        r = maximise_power(S)
        t_M = min(t_M, time.perf_counter() - t)
    print(f"\nλ_pt on {len(q)} feasible poses of (0.83, 0.46): leg_power_tensor {len(q) / t_S:,.0f} poses/s "
          f"({1e6 * t_S / len(q):.1f} µs/pose), maximiser {len(q) / t_M:,.0f} poses/s "
          f"({1e6 * t_M / len(q):.1f} µs/pose), together {len(q) / (t_S + t_M):,.0f} poses/s; "
          f"max stationarity residual {r.residual.max():.1e}")
    if not args.no_sweep:
        n = args.sweep
        t = time.perf_counter()
        res = sweep(n, n, "coarse", processes=os.cpu_count())
        dt = time.perf_counter() - t
        print(f"\nsweep {n}×{n} coarse, {os.cpu_count()} processes: {dt:.1f} s ({res.n_computed} designs computed, "
              f"{int(res.mirrored.sum())} mirrored), {int((~res.empty).sum())} non-empty, "
              f"{len(res.pareto)} on the Pareto front")
        for row in res.pareto_front():
            print(f"   a={row[0]:.3f} alpha={row[1]:.3f} 1/V_T={row[2]:.2f} Γ_pt={row[3]:.3f}")


if __name__ == "__main__":
    main()
