"""Error bars of V_T and Γ_pt against a converged Monte Carlo reference.

Usage:
  python benchmarks/error_bars.py --reference [--points 6000000]   # (re)compute benchmarks/data/error_reference.json
  python benchmarks/error_bars.py [--presets coarse,standard] [--markdown]   # the coverage table

The reference of each design is a stratified Monte Carlo estimate: the bounding box of the design's `fine`
feasible set (32×48 or 24×36 if `fine` finds no cell), dilated by three fine cells on the h and φz faces (φx, φy up to ±γ_max), is split into
``--points`` equal boxes and one uniform random pose is drawn in each; V_T = box volume × feasible fraction,
Γ_pt = mean λ_pt over the feasible poses. Its quoted σ is the plain Monte Carlo one (binomial for V_T,
std(λ)/√n for Γ_pt), an upper bound for stratified sampling. A feasible pose in the dilation layer would
mean the box is too small: it is reported (``shell_hits``) and never happened for the stored designs.

The coverage table evaluates every design at each preset with `adaptive=False` (the preset's grid exactly,
as an explicit resolution) and with the named preset (adaptive refinement), and counts how often
|estimate − reference| ≤ 2·sqrt(σ² + σ_ref²), with the median of |estimate − reference|/σ.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from rpsp.kinematics import evaluate_constraints
from rpsp.model import TABLE_I_DESIGNS, make_model
from rpsp.objectives import RESOLUTIONS, evaluate_design
from rpsp.objectives.evaluate import lambda_pt

DATA = Path(__file__).resolve().parent / "data" / "error_reference.json"
BOX_A, BOX_ALPHA = (0.45, 1.5), (0.0, math.pi / 2)  # the default design box (rpsp.optimize.design)


def model_of(d: dict):
    return make_model(d["a"], d["alpha"], params={"kci_min": 0.0} if d["kci"] == "off" else None)


def designs(seed: int = 2027, n_random: int = 20, n_small: int = 4) -> list[dict]:
    """Table I (KCI off and default), the thin (0.7397, 0) both ways, the ``n_small`` smallest non-empty
    KCI-limited designs of a 12×12 grid over the default box (near-empty), and ``n_random`` random designs of
    the default box that are non-empty at `standard` (KCI alternately off and default)."""
    out = []
    for name, (a, al) in TABLE_I_DESIGNS.items():
        for kci in ("off", "default"):
            out.append({"name": name, "a": a, "alpha": al, "kci": kci})
    for kci in ("off", "default"):
        out.append({"name": "thin", "a": 0.7397, "alpha": 0.0, "kci": kci})
    small = []
    for a in np.linspace(*BOX_A, 12):
        for al in np.linspace(*BOX_ALPHA, 12):
            d = {"a": round(float(a), 4), "alpha": min(round(float(al), 4), 1.5707), "kci": "default"}
            e = evaluate_design(model_of(d), {"n_h": 24, "n_phi": 36})
            if not e.empty:
                small.append((e.volume, d))
    small.sort(key=lambda t: t[0])
    for i, (_, d) in enumerate(small[:n_small]):
        out.append({"name": f"small_{i + 1}", **d})
    rng = np.random.default_rng(seed)
    while sum(d["name"].startswith("random") for d in out) < n_random:
        k = sum(d["name"].startswith("random") for d in out)
        d = {"name": f"random_{k + 1}", "a": round(float(rng.uniform(*BOX_A)), 4),
             "alpha": round(float(rng.uniform(*BOX_ALPHA)), 4), "kci": "off" if k % 2 == 0 else "default"}
        if not evaluate_design(model_of(d), {"n_h": 24, "n_phi": 36}).empty:
            out.append(d)
    return out


def reference(d: dict, n_points: int, seed: int, chunk: int = 1 << 20) -> dict:
    m = model_of(d)
    t0 = time.process_time()
    for grid in ({"n_h": 40, "n_phi": 56}, {"n_h": 32, "n_phi": 48}, {"n_h": 24, "n_phi": 36}):
        e = evaluate_design(m, grid, keep_workspace=True)  # the box of the finest non-empty grid
        if not e.empty:
            break
    if e.empty:
        return {**d, "empty": True, "V": 0.0, "V_sigma": 0.0, "G": None, "G_sigma": None}
    ws = e.workspace
    lat = ws.lattice
    (i0, i1), (j0, j1), (l0, l1), (k0, k1) = ws.box
    pad = 3
    g = lat.gamma
    lo = np.array([lat.h0 + (i0 - pad) * lat.dh, max(-g, -g + (j0 - pad) * lat.dphi),
                   max(-g, -g + (l0 - pad) * lat.dphi), math.pi / 4 + (k0 - pad) * lat.dphi])
    hi = np.array([lat.h0 + (i1 + pad) * lat.dh, min(g, -g + (j1 + pad) * lat.dphi),
                   min(g, -g + (l1 + pad) * lat.dphi), math.pi / 4 + (k1 + pad) * lat.dphi])
    lo[0] = max(lo[0], 1e-6)
    inner_lo = lo + np.array([pad * lat.dh, 0, 0, pad * lat.dphi])
    inner_hi = hi - np.array([pad * lat.dh, 0, 0, pad * lat.dphi])
    ext = hi - lo
    # strata: as close to cubes in (Δh, Δφ) units as the count allows
    scale = ext / np.array([lat.dh, lat.dphi, lat.dphi, lat.dphi])
    dims = np.maximum(1, np.round(scale * (n_points / np.prod(scale)) ** 0.25)).astype(np.int64)
    n = int(np.prod(dims))
    size = ext / dims
    rng = np.random.default_rng(seed)
    n_feas = 0
    lam_sum = lam_sq = 0.0
    shell = 0
    for s in range(0, n, chunk):
        flat = np.arange(s, min(n, s + chunk))
        idx = np.stack(np.unravel_index(flat, dims), axis=1)
        q = lo + (idx + rng.random(idx.shape)) * size
        with np.errstate(all="ignore"):
            f = evaluate_constraints(m, q, with_kci=m.kci_min > 0).feasible
        qf = q[f]
        shell += int(np.sum(np.any((qf < inner_lo) | (qf > inner_hi), axis=1)))
        n_feas += len(qf)
        if len(qf):
            lam = lambda_pt(m, qf)
            lam_sum += float(lam.sum())
            lam_sq += float((lam ** 2).sum())
    p = n_feas / n
    vol_box = float(np.prod(ext))
    G = lam_sum / n_feas if n_feas else None
    G_sig = math.sqrt(max(lam_sq / n_feas - G ** 2, 0.0) / n_feas) if n_feas > 1 else None
    return {**d, "empty": n_feas == 0, "V": vol_box * p, "V_sigma": vol_box * math.sqrt(p * (1 - p) / n),
            "G": G, "G_sigma": G_sig, "n_points": n, "n_feasible": n_feas, "shell_hits": shell,
            "box_lo": lo.tolist(), "box_hi": hi.tolist(), "cpu_s": round(time.process_time() - t0, 1)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reference", action="store_true", help="recompute the stored Monte Carlo references")
    ap.add_argument("--points", type=int, default=6_000_000)
    ap.add_argument("--presets", default="coarse,standard")
    ap.add_argument("--markdown", action="store_true", help="the summary table only")
    ap.add_argument("--only", help="comma-separated design indices (with --reference: recompute those)")
    args = ap.parse_args()
    if args.reference:
        ds = designs()
        old = json.loads(DATA.read_text())["designs"] if DATA.exists() else []
        only = None if args.only is None else {int(x) for x in args.only.split(",")}
        out = []
        for i, d in enumerate(ds):
            prev = next((r for r in old if all(r.get(k) == d[k] for k in ("a", "alpha", "kci"))), None)
            if prev is not None and (only is None or i not in only) and os.environ.get("FORCE") is None:
                out.append(prev)
                continue
            r = reference(d, args.points, seed=1000 + i)
            out.append(r)
            print(json.dumps(r), flush=True)
            DATA.write_text(json.dumps({"method": "stratified Monte Carlo, one pose per stratum", "points": args.points,
                                        "designs": out + [x for x in old if x not in out and False]}, indent=1))
        DATA.write_text(json.dumps({"method": "stratified Monte Carlo, one pose per stratum", "points": args.points,
                                    "designs": out}, indent=1))
        return
    refs = [r for r in json.loads(DATA.read_text())["designs"] if not r["empty"]]
    presets = args.presets.split(",")
    rows = coverage_rows(refs, presets)
    print_table(rows, presets, markdown=args.markdown)


def z_scores(ev, r: dict) -> tuple[float, float] | None:
    """(V, Γ) errors against the reference in units of sqrt(σ² + σ_ref²); None when the estimate is empty."""
    if ev.empty:
        return None
    zv = (ev.volume - r["V"]) / math.hypot(ev.volume_error, r["V_sigma"])
    zg = (ev.gamma_pt - r["G"]) / math.hypot(ev.gamma_pt_error, r["G_sigma"])
    return zv, zg


def coverage_rows(refs: list[dict], presets: list[str]) -> list[dict]:
    """Per design and preset: the preset's grid exactly (explicit) and the named preset (adaptive)."""
    out = []
    for r in refs:
        m = model_of(r)
        for p in presets:
            for mode, res in (("grid", RESOLUTIONS[p].to_dict()), ("named", p)):
                t = time.perf_counter()
                ev = evaluate_design(m, res)
                z = z_scores(ev, r)
                out.append({"design": r["name"], "kci": r["kci"], "preset": p, "mode": mode, "empty": ev.empty,
                            "zV": None if z is None else z[0], "zG": None if z is None else z[1],
                            "dV": ev.volume / r["V"] - 1, "dG": None if ev.empty else ev.gamma_pt / r["G"] - 1,
                            "sV": ev.volume_rel_error, "sG": ev.gamma_pt_rel_error, "met": ev.tolerance_met,
                            "grid": f"{ev.resolution.n_h}×{ev.resolution.n_phi}", "s": time.perf_counter() - t})
    return out


def summary(rows: list[dict]) -> dict:
    ok = [r for r in rows if not r["empty"]]
    zv = np.abs([r["zV"] for r in ok])
    zg = np.abs([r["zG"] for r in ok])
    return {"n": len(rows), "empty": len(rows) - len(ok), "cov_V": float(np.mean(zv <= 2)) if len(ok) else None,
            "cov_G": float(np.mean(zg <= 2)) if len(ok) else None,
            "med_V": float(np.median(zv)) if len(ok) else None, "med_G": float(np.median(zg)) if len(ok) else None,
            "max_dV": float(np.max(np.abs([r["dV"] for r in ok]))) if len(ok) else None,
            "max_dG": float(np.max(np.abs([r["dG"] for r in ok]))) if len(ok) else None,
            "met": sum(1 for r in ok if r["met"] is True), "not_met": sum(1 for r in ok if r["met"] is False)}


def print_table(rows: list[dict], presets: list[str], markdown: bool = False) -> None:
    if not markdown:
        for r in rows:
            print(f"{r['design']:12s} {r['kci']:7s} {r['preset']:8s} {r['mode']:5s} {r['grid']:6s} "
                  + ("empty" if r["empty"] else
                     f"dV {r['dV'] * 100:+6.2f}% ±{r['sV'] * 100:.2f}% z {r['zV']:+5.2f} | dG {r['dG'] * 100:+6.2f}% "
                     f"±{r['sG'] * 100:.2f}% z {r['zG']:+5.2f} met {r['met']}") + f" {r['s']:.2f}s")
    print("| preset | mode | designs | empty | V within 2σ | median abs(err)/σ V | max abs ΔV | Γ within 2σ | "
          "median abs(err)/σ Γ | max abs ΔΓ | tolerance met / not |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for p in presets:
        for mode in ("grid", "named"):
            s = summary([r for r in rows if r["preset"] == p and r["mode"] == mode])
            print(f"| {p} | {'exact grid' if mode == 'grid' else 'named (adaptive)'} | {s['n']} | {s['empty']} | "
                  f"{s['cov_V']:.0%} | {s['med_V']:.2f} | {s['max_dV']:.2%} | {s['cov_G']:.0%} | {s['med_G']:.2f} | "
                  f"{s['max_dG']:.2%} | {s['met']} / {s['not_met']} |")


if __name__ == "__main__":
    main()
