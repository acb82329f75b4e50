"""Benchmark of the objectives: wall time per design at each preset, λ_pt throughput, a 30×30 sweep.

Usage: python benchmarks/bench_objectives.py [--presets coarse,standard,fine] [--sweep 30] [--no-sweep] [--repeat 3]
       [--baseline REF [--after REF2] [--rounds 3]]
Run single-threaded (OMP_NUM_THREADS=1, taskset -c 0); per-design times are seconds of the process's CPU
time (time.process_time: on a shared core the wall time also counts the other processes' slices), best of
--repeat runs.
With ``--baseline REF`` the same measurements run alternately against the core of commit REF (a git worktree,
benchmarks/_baseline.py) and this tree's (or commit REF2's), ``--rounds`` times each; the table gives both and the ratio.
Targets (issue 16): standard ≤ 0.1 s/design, coarse ≤ 10 ms, λ_pt ≥ 500,000 poses/s.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from rpsp.dynamics import leg_power_tensor
from rpsp.model import TABLE_I_DESIGNS, make_model
from rpsp.objectives import evaluate_design, feasible_set, maximise_power, sweep


LAMBDA_DESIGNS = {"mogeo_1": (0.83, 0.46), "non_optimal": (0.5, math.pi / 4)}


def measure(presets: list[str], repeat: int) -> dict:
    """CPU seconds per design and preset (best of ``repeat``) and λ_pt throughputs (poses/s, CPU time); only
    APIs that older cores have too (so that --baseline can run this against them)."""
    import rpsp
    from rpsp.objectives import evaluate as ev
    rows = []
    for preset in presets:
        for name, (a, al) in TABLE_I_DESIGNS.items():
            for params, lab in ((None, "0.05"), ({"kci_min": 0.0}, "off")):
                m = make_model(a, al, params=params)
                evaluate_design(m, "coarse")  # warm-up
                t_ws = dt = math.inf
                for _ in range(repeat):
                    t = time.process_time()
                    feasible_set(m, preset)
                    t_ws = min(t_ws, time.process_time() - t)
                    t = time.process_time()
                    e = evaluate_design(m, preset)
                    dt = min(dt, time.process_time() - t)
                rows.append({"design": name, "preset": preset, "kci": lab, "cells": int(e.n_feasible),
                             "evaluated": int(e.n_evaluated), "wall": dt, "feasible_set": t_ws,
                             "volume": float(e.volume), "gamma_pt": e.gamma_pt})
    lam = {}
    for name, (a, al) in LAMBDA_DESIGNS.items():
        m = make_model(a, al, params={"kci_min": 0.0})
        q = feasible_set(m, "standard").feasible_poses()
        t_S = t_M = t_P = math.inf
        for _ in range(repeat):
            t = time.process_time()
            S = leg_power_tensor(m, q)
            t_S = min(t_S, time.process_time() - t)
            t = time.process_time()
            r = maximise_power(S)
            t_M = min(t_M, time.process_time() - t)
            t = time.process_time()
            pm = ev.power_maximum(m, q)
            t_P = min(t_P, time.process_time() - t)
        lam[name] = {"poses": len(q), "tensor": len(q) / t_S, "maximiser": len(q) / t_M,
                     "lambda_pt": len(q) / t_P, "max_residual": float(pm.residual.max()),
                     "lam_rel_diff": float(np.max(np.abs(pm.lam - r.lam)) / np.max(np.abs(r.lam)))}
    return {"rpsp_path": str(Path(rpsp.__file__).resolve()), "rows": rows, "lambda": lam}


def print_table(res: dict) -> None:
    print("\n| design | preset | KCI | cells | evaluated poses | CPU s | feasible set s | boundary supersampling + λ_pt s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in res["rows"]:
        print(f"| {r['design']} | {r['preset']} | {r['kci']} | {r['cells']} | {r['evaluated']} | {r['wall']:.3f} | "
              f"{r['feasible_set']:.3f} | {max(r['wall'] - r['feasible_set'], 0):.3f} |")
    for name, x in res["lambda"].items():
        a, al = LAMBDA_DESIGNS[name]
        print(f"\nλ_pt on {x['poses']} feasible poses of ({a:.2f}, {al:.4g}): leg_power_tensor {x['tensor']:,.0f} "
              f"poses/s, maximiser {x['maximiser']:,.0f} poses/s, λ_pt as the evaluation runs it "
              f"(objectives.evaluate.power_maximum) {x['lambda_pt']:,.0f} poses/s; max stationarity residual "
              f"{x['max_residual']:.1e}")


def best_of_rounds(runs: list[dict]) -> dict:
    """Each figure's best over the rounds (least wall time, most poses/s)."""
    out = json.loads(json.dumps(runs[0]))
    for r in runs[1:]:
        for row, o in zip(r["rows"], out["rows"]):
            o["wall"] = min(o["wall"], row["wall"])
            o["feasible_set"] = min(o["feasible_set"], row["feasible_set"])
        for name, x in r["lambda"].items():
            for k in ("tensor", "maximiser", "lambda_pt"):
                out["lambda"][name][k] = max(out["lambda"][name][k], x[k])
    return out


def print_comparison(sha: str, label: str, before: dict, after: dict) -> None:
    print(f"\nbefore = commit {sha[:10]}, after = {label}; speed-up = before/after")
    print("\n| design | preset | KCI | cells before / after | CPU s before | CPU s after | speed-up | "
          "Γ_pt before | Γ_pt after |")
    print("|---|---|---|---|---|---|---|---|---|")
    for b, a in zip(before["rows"], after["rows"]):
        gb = "" if b["gamma_pt"] is None else f"{b['gamma_pt']:.6g}"
        ga = "" if a["gamma_pt"] is None else f"{a['gamma_pt']:.6g}"
        print(f"| {a['design']} | {a['preset']} | {a['kci']} | {b['cells']} / {a['cells']} | {b['wall']:.4f} | "
              f"{a['wall']:.4f} | {b['wall'] / a['wall']:.2f}× | {gb} | {ga} |")
    print("\n| λ_pt poses/s | design | before | after | speed-up |")
    print("|---|---|---|---|---|")
    for name in after["lambda"]:
        for k, lab in (("tensor", "leg_power_tensor"), ("maximiser", "maximise_power"),
                       ("lambda_pt", "λ_pt as evaluated (tensor + maximiser)")):
            b, a = before["lambda"][name][k], after["lambda"][name][k]
            print(f"| {lab} | {name} | {b:,.0f} | {a:,.0f} | {a / b:.2f}× |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default="coarse,standard")
    ap.add_argument("--sweep", type=int, default=30)
    ap.add_argument("--no-sweep", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="timings are the best of this many runs")
    ap.add_argument("--baseline", default=None, help="a git commit to compare with, alternately in this run")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds per tree with --baseline")
    ap.add_argument("--after", default=None, help="with --baseline: a commit instead of this working tree")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    presets = args.presets.split(",")
    if args.json:
        print(json.dumps(measure(presets, args.repeat)))
        return
    print(f"cores: {os.cpu_count()}; load average {os.getloadavg()[0]:.2f} at start")
    if args.baseline:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _baseline import alternate
        sha, label, before, after = alternate(Path(__file__).resolve(), ["--presets", args.presets, "--repeat",
                                                                         str(args.repeat)], args.baseline,
                                              args.rounds, args.after)
        print_comparison(sha, label, best_of_rounds(before), best_of_rounds(after))
        print(f"\nload average {os.getloadavg()[0]:.2f} at the end")
        return
    print_table(measure(presets, args.repeat))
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
