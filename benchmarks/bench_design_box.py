"""CPU time of one design's evaluation over the whole default design box, at `coarse` and `standard`.

Usage: python benchmarks/bench_design_box.py [--n 8] [--presets coarse,standard] [--repeat 2]
       [--baseline REF [--after REF2] [--rounds 1]] [--designs "a,alpha;a,alpha"] [--json-out FILE]

Designs: an n×n grid over the default box (a ∈ [0.45, 1.5], α ∈ [0, π/2], ends included) plus (0.5, π/4),
each with the KCI filter (kci_min 0.05) and without (kci_min 0), evaluated by the named preset (refined to
its tolerance where the core does that). Per design and preset the figure is the best of ``--repeat`` runs
in process CPU seconds (time.process_time: on a shared core the wall time also counts other processes),
after one warm-up evaluation of the design. Printed: max, median and 90th percentile over the box per preset
and KCI setting, the five slowest designs, and how many meet issue 16's targets (standard ≤ 0.1 s, coarse ≤
10 ms). With ``--baseline REF`` the same measurement runs alternately against the core of commit REF (a git
worktree, benchmarks/_baseline.py) and this tree (or commit REF2), ``--rounds`` times each, best per design.
Run single-threaded on one core: OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 taskset -c 0.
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

BOX_A, BOX_ALPHA = (0.45, 1.5), (0.0, math.pi / 2)  # rpsp.optimize.design.DEFAULT_BOUNDS
TARGETS = {"coarse": 0.010, "standard": 0.100}


def designs(n: int, only: str | None = None) -> list[tuple[float, float]]:
    if only:  # "a,alpha;a,alpha;...": these designs instead of the grid
        return [tuple(float(x) for x in d.split(",")) for d in only.split(";")]
    out = [(float(a), float(al)) for a in np.linspace(*BOX_A, n) for al in np.linspace(*BOX_ALPHA, n)]
    return out + [(0.5, math.pi / 4)]


def measure(n: int, presets: list[str], repeat: int, only: str | None = None) -> dict:
    """Per design, KCI setting and preset: best-of-``repeat`` CPU seconds and the result's figures (only
    APIs that older cores have too, so that --baseline can run this against them)."""
    import rpsp
    from rpsp.model import make_model
    from rpsp.objectives import evaluate_design
    evaluate_design(make_model(0.83, 0.46), "coarse")  # compile / load the kernels
    rows = []
    for kci in ("on", "off"):
        for a, al in designs(n, only):
            m = make_model(a, al, params=None if kci == "on" else {"kci_min": 0.0})
            for p in presets:
                e = evaluate_design(m, p)  # warm-up (first-use paths, e.g. the empty design's report)
                best = math.inf
                for _ in range(repeat):
                    t = time.process_time()
                    e = evaluate_design(m, p)
                    best = min(best, time.process_time() - t)
                rows.append({"a": a, "alpha": al, "kci": kci, "preset": p, "cpu_s": best, "empty": bool(e.empty),
                             "cells": int(e.n_feasible), "grid": f"{e.resolution.n_h}x{e.resolution.n_phi}",
                             "volume": float(e.volume), "gamma_pt": e.gamma_pt,
                             "gamma_pt_rel_error": getattr(e, "gamma_pt_rel_error", None),
                             "tolerance_met": getattr(e, "tolerance_met", None)})
    return {"rpsp_path": str(Path(rpsp.__file__).resolve()), "rows": rows}


def best_of(runs: list[dict]) -> dict:
    out = json.loads(json.dumps(runs[0]))
    for r in runs[1:]:
        for row, o in zip(r["rows"], out["rows"]):
            o["cpu_s"] = min(o["cpu_s"], row["cpu_s"])
    return out


def summary(res: dict, presets: list[str]) -> dict:
    out = {}
    for p in presets:
        for kci in ("on", "off"):
            r = [x for x in res["rows"] if x["preset"] == p and x["kci"] == kci]
            t = np.array([x["cpu_s"] for x in r])
            out[(p, kci)] = {"n": len(r), "max": float(t.max()), "median": float(np.median(t)),
                             "p90": float(np.percentile(t, 90)), "met": int(np.sum(t <= TARGETS.get(p, math.inf))),
                             "slowest": sorted(r, key=lambda x: -x["cpu_s"])[:5]}
    return out


def print_summary(res: dict, presets: list[str], label: str = "") -> None:
    s = summary(res, presets)
    print(f"\n{label}| preset | KCI filter | designs | max CPU s | median | 90th percentile | within target |")
    print("|---|---|---|---|---|---|---|")
    for (p, kci), x in s.items():
        print(f"| {p} | {kci} | {x['n']} | {x['max']:.4f} | {x['median']:.4f} | {x['p90']:.4f} | "
              f"{x['met']} / {x['n']} (≤ {TARGETS.get(p, math.inf):g} s) |")
    for (p, kci), x in s.items():
        sl = ", ".join(f"({r['a']:.3f}, {r['alpha']:.3f}) {r['cpu_s'] * 1e3:.0f} ms {r['cells']} cells {r['grid']}"
                       for r in x["slowest"])
        print(f"  slowest {p} KCI {kci}: {sl}")


def print_comparison(sha: str, label: str, before: dict, after: dict, presets: list[str]) -> None:
    sb, sa = summary(before, presets), summary(after, presets)
    print(f"\nbefore = commit {sha[:10]}, after = {label}; ratio = before/after")
    print("\n| preset | KCI filter | designs | max CPU s before | after | ratio | median before | after | ratio |")
    print("|---|---|---|---|---|---|---|---|---|")
    for k in sa:
        b, a = sb[k], sa[k]
        print(f"| {k[0]} | {k[1]} | {a['n']} | {b['max']:.4f} | {a['max']:.4f} | {b['max'] / a['max']:.2f}× | "
              f"{b['median']:.4f} | {a['median']:.4f} | {b['median'] / a['median']:.2f}× |")
    ratios = [rb["cpu_s"] / ra["cpu_s"] for rb, ra in zip(before["rows"], after["rows"]) if ra["cpu_s"] > 0]
    print(f"\nper-design ratio before/after: median {np.median(ratios):.2f}×, min {min(ratios):.2f}×, "
          f"max {max(ratios):.2f}×")
    print_summary(before, presets, "before ")
    print_summary(after, presets, "after ")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=8, help="n×n designs over the default box (plus (0.5, π/4))")
    ap.add_argument("--presets", default="coarse,standard")
    ap.add_argument("--repeat", type=int, default=2, help="timings are the best of this many runs")
    ap.add_argument("--baseline", default=None, help="a git commit to compare with, alternately in this run")
    ap.add_argument("--rounds", type=int, default=1, help="alternating rounds per tree with --baseline")
    ap.add_argument("--after", default=None, help="with --baseline: a commit instead of this working tree")
    ap.add_argument("--designs", default=None, help='"a,alpha;a,alpha;...": these designs instead of the grid')
    ap.add_argument("--json-out", default=None, help="write the raw rows (JSON) to this file")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    presets = args.presets.split(",")
    if args.json:
        print(json.dumps(measure(args.n, presets, args.repeat, args.designs)))
        return
    t0 = time.time()
    print(f"cores: {os.cpu_count()}; load average {os.getloadavg()[0]:.2f} at start")
    if args.baseline:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _baseline import alternate
        extra = ["--designs", args.designs] if args.designs else []
        sha, label, before, after = alternate(Path(__file__).resolve(), ["--n", str(args.n), "--presets",
                                                                         args.presets, "--repeat", str(args.repeat),
                                                                         *extra], args.baseline, args.rounds,
                                              args.after)
        b, a = best_of(before), best_of(after)
        print_comparison(sha, label, b, a, presets)
        out = {"baseline": sha, "after": label, "before": b, "after_rows": a}
    else:
        out = measure(args.n, presets, args.repeat, args.designs)
        print_summary(out, presets)
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end; {time.time() - t0:.0f} s wall")
    if args.json_out:  # the rows and the command, not the import paths of this machine
        for k in ("before", "after_rows"):
            if isinstance(out.get(k), dict):
                out[k].pop("rpsp_path", None)
        out.pop("rpsp_path", None)
        out["command"] = " ".join(["python", "benchmarks/bench_design_box.py", *sys.argv[1:]])
        Path(args.json_out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
