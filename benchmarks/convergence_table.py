"""V_T and Γ_pt against grid size: Table I's designs (KCI filter off and default) and random designs.

Usage: python benchmarks/convergence_table.py [--random 10] [--seed 2026] [--json FILE]

The reference for every design is the mean of its three finest grids (48×64, 48×72, 56×80); their spread
(max − min over the three, relative to the mean) is printed as the reference's own uncertainty, the lattice's
aliasing floor. Each table row gives the relative change against that reference; the summary gives, per
preset, the largest |ΔV_T| and |ΔΓ_pt| over the designs. CPU seconds are single-threaded process time.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from rpsp.model import TABLE_I_DESIGNS, make_model
from rpsp.objectives import RESOLUTIONS, evaluate_design

REFERENCE = [(48, 64), (48, 72), (56, 80)]
GRIDS = [(12, 16), (16, 24), (24, 32), (24, 36), (32, 48), (40, 56)] + REFERENCE


def random_designs(n: int, seed: int) -> list[tuple[str, float, float]]:
    """n designs (a ∈ [0.5, 1.3] m, α ∈ [0.15, 1.42] rad) whose workspace is non-empty at coarse (preset default)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a, al = float(rng.uniform(0.5, 1.3)), float(rng.uniform(0.15, 1.42))
        if not evaluate_design(make_model(a, al), "coarse").empty:
            out.append((f"random_{len(out) + 1}", round(a, 4), round(al, 4)))
    return out


def study(name: str, a: float, al: float, kci: str) -> dict:
    m = make_model(a, al, params={"kci_min": 0.0} if kci == "off" else None)
    rows = []
    for n_h, n_phi in GRIDS:
        t = time.process_time()
        e = evaluate_design(m, {"n_h": n_h, "n_phi": n_phi})
        rows.append({"n_h": n_h, "n_phi": n_phi, "empty": e.empty, "V": e.volume, "G": e.gamma_pt,
                     "cells": e.n_feasible, "cpu_s": time.process_time() - t})
        if e.empty and n_phi >= 24:
            break
    out = {"design": name, "a": a, "alpha": al, "kci": kci, "rows": rows}
    ref = [r for r in rows if (r["n_h"], r["n_phi"]) in REFERENCE and not r["empty"]]
    if len(ref) == len(REFERENCE):
        V = np.array([r["V"] for r in ref])
        G = np.array([r["G"] for r in ref])
        out["ref"] = {"V": float(V.mean()), "G": float(G.mean()),
                      "spread_V": float((V.max() - V.min()) / V.mean()), "spread_G": float((G.max() - G.min()) / G.mean())}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--random", type=int, default=10, help="random designs besides Table I's")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--json", help="write the raw results to this file")
    args = ap.parse_args()
    presets = {(v.n_h, v.n_phi): k for k, v in RESOLUTIONS.items()}
    designs = [(n, a, al) for n, (a, al) in TABLE_I_DESIGNS.items()] + random_designs(args.random, args.seed)
    results = []
    print("| design | KCI | grid | preset | cells | V_T (m·rad³) | ΔV_T | Γ_pt (W) | ΔΓ_pt | CPU s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, a, al in designs:
        for kci in ("off", "default"):
            s = study(name, a, al, kci)
            results.append(s)
            ref = s.get("ref")
            for r in s["rows"]:
                lab = f"{name} ({a:.3g}, {al:.3f})"
                grid = f"{r['n_h']}×{r['n_phi']}"
                if r["empty"]:
                    print(f"| {lab} | {kci} | {grid} | {presets.get((r['n_h'], r['n_phi']), '')} | 0 | empty | | | | "
                          f"{r['cpu_s']:.2f} |")
                    continue
                dv = f"{100 * (r['V'] / ref['V'] - 1):+.2f} %" if ref else ""
                dg = f"{100 * (r['G'] / ref['G'] - 1):+.2f} %" if ref else ""
                print(f"| {lab} | {kci} | {grid} | {presets.get((r['n_h'], r['n_phi']), '')} | {r['cells']} | "
                      f"{r['V']:.5f} | {dv} | {r['G']:.4f} | {dg} | {r['cpu_s']:.2f} |", flush=True)
            if ref:
                print(f"| {name} | {kci} | reference | mean of {len(REFERENCE)} finest | | {ref['V']:.5f} | "
                      f"spread {100 * ref['spread_V']:.2f} % | {ref['G']:.4f} | spread {100 * ref['spread_G']:.2f} % | |")
    # summary per preset (and the old standard 24×32) over the designs with a reference
    print("\n| grid | preset | designs | max abs ΔV_T (Table I) | max abs ΔΓ_pt (Table I) | max abs ΔV_T (all) | "
          "max abs ΔΓ_pt (all) | max CPU s |")
    print("|---|---|---|---|---|---|---|---|")
    for g in GRIDS[:-len(REFERENCE)]:
        dv_t, dg_t, dv_a, dg_a, cpu, n = 0.0, 0.0, 0.0, 0.0, 0.0, 0
        for s in results:
            ref = s.get("ref")
            r = next((r for r in s["rows"] if (r["n_h"], r["n_phi"]) == g), None)
            if not ref or r is None or r["empty"]:
                continue
            dv, dg = abs(r["V"] / ref["V"] - 1), abs(r["G"] / ref["G"] - 1)
            n += 1
            dv_a, dg_a, cpu = max(dv_a, dv), max(dg_a, dg), max(cpu, r["cpu_s"])
            if s["design"] in TABLE_I_DESIGNS:
                dv_t, dg_t = max(dv_t, dv), max(dg_t, dg)
        print(f"| {g[0]}×{g[1]} | {presets.get(g, '')} | {n} | {100 * dv_t:.2f} % | {100 * dg_t:.2f} % | "
              f"{100 * dv_a:.2f} % | {100 * dg_a:.2f} % | {cpu:.2f} |")
    sp = [max(s["ref"]["spread_V"], s["ref"]["spread_G"]) for s in results if s.get("ref")]
    print(f"\nreference spread (max over designs of the three finest grids' max − min): {100 * max(sp):.2f} %")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1, default=lambda x: None if isinstance(x, float) and math.isnan(x) else x)


if __name__ == "__main__":
    main()
