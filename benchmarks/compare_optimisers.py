"""Compare MOGEO, MOPSO and NSGA-II at equal evaluation budgets.

Default problem: the paper's design problem (eq. 94) at resolution ``coarse``, preset ``default``, with
``--kci off`` (``params={"kci_min": 0.0}``, the KCI filter off; the default) or ``--kci preset`` (the
preset's own ``kci_min`` = 0.05, filter on), against the front of a ``--sweep-n`` x ``--sweep-n`` grid of
designs (the grid ``rpsp.objectives.sweep`` evaluates, mirror symmetry in alpha included; evaluated here
through the same ``DesignProblem``). A design with feasible cell centres but no feasible sub-point (a sliver
thinner than the grid; seen with the KCI filter on) is an empty result of ``evaluate_design`` with
infeasibility 1e-12 (the runs of 2026-12-14 predate that fix and caught its ZeroDivisionError as
infeasibility 1e-9); such designs are listed in the JSON.
``--problem zdt1|zdt2`` runs the same comparison on ZDT (30 variables) against the analytic front.
``--problem spec5`` is design to a specification (issue 14): 5 variables (a, alpha, s_min, s_max, b_max), 3
objectives (1/V_T, force_peak, stroke_range), the spec :data:`SPEC5` (an envelope, a heave sine, force_max),
at ``--resolution`` (default coarse), scored against a scrambled-Sobol reference set of ``--sample-n``
designs (its feasible non-dominated set is the "sweep" front of the tables); NSGA-III runs too.

For every budget and algorithm it prints, as mean ± std over the seeds: the hypervolume as a fraction of
the reference front's, IGD (objectives normalised by the sweep front's ideal and nadir), wall time and
evaluations per CPU second (the script's own process time, so with ``--processes 1`` it does not
depend on other jobs sharing the core); then the C-metric between MOGEO and MOPSO (are MOGEO's designs dominated by
MOPSO's?). The hypervolume reference point is the sweep front's nadir plus 10 % of its range.

Two reference fronts for the design problem: the sweep's (a grid, so designs between grid points can beat
it: fractions above 1 are possible) and the "union" front, the non-dominated union of the sweep front and
every final front of this run (all algorithms, budgets and seeds) -- the best front known. For ZDT both
are the analytic front.

    .venv/bin/python benchmarks/compare_optimisers.py --problem zdt1 --budgets 500 2000 10000 --seeds 5
    .venv/bin/python benchmarks/compare_optimisers.py --kci preset --budgets 500 2000 --json out.json
    .venv/bin/python benchmarks/compare_optimisers.py --problem spec5 --budgets 2000 10000 --seeds 3 \
        --sample-n 8192 --json spec5.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

from rpsp.optimize import coverage, hypervolume, igd, nondominated, run_optimizer

ALGOS = ("mogeo", "mopso", "nsga2")
ALGOS_SPEC = ALGOS + ("nsga3",)
#: the spec5 problem: a box of poses around the paper's h range, a heave sine, an actuator force limit
SPEC5 = {"envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.05, 0.03, 0.03, 0.05], "n": 3},
         "duty_cycles": [{"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.05,
                                                           "frequency": 0.5, "centre": [1.95, 0, 0, 0.7854],
                                                           "duration": 2.0}, "n_samples": 101}],
         "limits": {"force_max": 2000.0}}
VARIABLES5 = {"a": (0.6, 1.2), "alpha": (0.2, 1.2), "s_min": (1.6, 1.9), "s_max": (2.1, 2.5), "b_max": (0.8, 1.4)}
OBJECTIVES3 = ("inv_volume", "force_peak", "stroke_range")


class _Memo:
    """A problem's evaluate memoised on the exact x (optimisers re-evaluate identical points); ``cache``
    holds one entry per unique point, cleared between runs."""

    def __init__(self, problem):
        self.p = problem
        self.cache: dict = {}
        for k in ("n_var", "n_obj", "n_constr", "xl", "xu", "var_names"):
            setattr(self, k, getattr(problem, k))
        self.hv_ref = None

    def evaluate(self, X):
        X = np.asarray(X, dtype=float)
        todo = [i for i, x in enumerate(X) if x.tobytes() not in self.cache]
        if todo:
            F, G = self.p.evaluate(X[todo])
            for i, f, g in zip(todo, F, G):
                self.cache[X[i].tobytes()] = (f, g)
        F = np.array([self.cache[x.tobytes()][0] for x in X])
        G = np.array([self.cache[x.tobytes()][1] for x in X]).reshape(len(X), self.n_constr)
        return F, G


def make_spec5(args):
    from rpsp.optimize import SpecProblem
    from rpsp.optimize.sampling import sample_points

    res = json.loads(args.resolution) if args.resolution.startswith("{") else args.resolution
    problem = _Memo(SpecProblem(variables=VARIABLES5, objectives=list(OBJECTIVES3), spec=SPEC5, resolution=res))
    t0 = time.perf_counter()
    X = sample_points(problem.xl, problem.xu, args.sample_n, "sobol", seed=12345)
    F, G = problem.evaluate(X)
    feas = np.maximum(G, 0).sum(axis=1) <= 0
    if not feas.any():
        raise SystemExit("spec5: no feasible design in the reference sample")
    front = np.unique(F[feas][nondominated(F[feas])], axis=0)
    info = {"sweep_s": time.perf_counter() - t0, "sweep_designs": int(len(X)), "sweep_feasible": int(feas.sum()),
            "variables": {k: list(v) for k, v in VARIABLES5.items()}, "objectives": list(OBJECTIVES3),
            "spec": SPEC5, "resolution": res}
    problem.cache.clear()
    print(f"Sobol reference set: {len(front)} non-dominated of {info['sweep_feasible']} feasible in "
          f"{len(X)} designs ({info['sweep_s']:.1f} s)", file=sys.stderr)
    ideal, nadir = front.min(axis=0), front.max(axis=0)
    ref = nadir + 0.1 * (nadir - ideal)
    problem.hv_ref = ref
    return problem, front, ref, info


def make_problem(args):
    """-> (problem, reference front, reference point, info dict)."""
    if args.problem == "spec5":
        return make_spec5(args)
    if args.problem in ("zdt1", "zdt2"):
        from rpsp.optimize.problems import ZDT1, ZDT2

        problem = (ZDT1 if args.problem == "zdt1" else ZDT2)(30)
        return problem, problem.true_front(10_000), np.array([1.1, 1.1]), {}
    from rpsp.optimize.design import DEFAULT_BOUNDS, DesignProblem

    params = {"kci_min": 0.0} if args.kci == "off" else None
    zero_volume, cache = [], {}

    def evaluate_fn(designs):
        """evaluate_design per design, memoised on the exact (a, alpha) (the evaluation is deterministic;
        optimisers re-evaluate identical designs, e.g. clamped at a bound or a converged eagle). Designs
        empty only because the set is thinner than the grid (reason "resolution: ...") are recorded."""
        from rpsp.model import make_model
        from rpsp.objectives import evaluate_design

        out = []
        for a, al in designs:
            key = (float(a), float(al))
            if key not in cache:
                ev = evaluate_design(make_model(key[0], key[1], "default", params), "coarse")
                cache[key] = {"empty": bool(ev.empty), "infeasibility": float(ev.infeasibility),
                              "inv_volume": ev.inv_volume, "gamma_pt": ev.gamma_pt}
                if ev.empty and (ev.empty_reason or "").startswith("resolution:"):
                    zero_volume.append(key)
            out.append(cache[key])
        return out

    problem = DesignProblem("default", params, "coarse", evaluate_fn=evaluate_fn)
    problem.cache = cache
    info = {"params": params, "zero_volume_designs": zero_volume}
    if args.sweep_json and os.path.exists(args.sweep_json):
        with open(args.sweep_json) as fh:
            saved = json.load(fh)
        if saved["kci"] != args.kci or saved["sweep_n"] != args.sweep_n:
            raise SystemExit(f"{args.sweep_json} holds kci={saved['kci']} sweep_n={saved['sweep_n']}")
        front = np.asarray(saved["front"])
        info.update({k: saved[k] for k in ("sweep_s", "sweep_designs", "sweep_feasible")})
    else:
        # the reference grid: n x n designs over the bounds; (a, alpha) and (a, pi/2 - alpha) are the same
        # machine (twist convention, rpsp.objectives.sweep), so only alpha <= pi/4 is evaluated
        t0 = time.perf_counter()
        (a_lo, a_hi), (al_lo, al_hi) = DEFAULT_BOUNDS["a"], DEFAULT_BOUNDS["alpha"]
        A, AL = np.linspace(a_lo, a_hi, args.sweep_n), np.linspace(al_lo, al_hi, args.sweep_n)
        cols = [j for j in range(args.sweep_n) if j <= args.sweep_n - 1 - j]
        X = np.array([(a, AL[j]) for a in A for j in cols])
        F, G = problem.evaluate(X)
        feas = G[:, 0] <= 0
        front = np.unique(F[feas][nondominated(F[feas])], axis=0)
        info.update({"sweep_s": time.perf_counter() - t0, "sweep_designs": int(len(X)),
                     "sweep_feasible": int(feas.sum())})
        if args.sweep_json:
            with open(args.sweep_json, "w") as fh:
                json.dump({"kci": args.kci, "sweep_n": args.sweep_n, "front": front.tolist(),
                           "zero_volume_designs": list(zero_volume), **{k: info[k] for k in (
                               "sweep_s", "sweep_designs", "sweep_feasible")}}, fh, indent=1)
        cache.clear()  # optimiser runs start with an empty cache (sweep grid points are not reused)
    print(f"sweep front: {len(front)} points from a {args.sweep_n}x{args.sweep_n} grid "
          f"({info['sweep_designs']} designs evaluated, {info['sweep_feasible']} feasible; "
          f"{info['sweep_s']:.1f} s)", file=sys.stderr)
    ideal, nadir = front.min(axis=0), front.max(axis=0)
    ref = nadir + 0.1 * (nadir - ideal)
    problem.hv_ref = ref
    return problem, front, ref, info


def _ms(v, fmt="{:.4f}"):
    v = np.asarray(v, dtype=float)
    if len(v) == 0:
        return "-"
    return f"{fmt.format(v.mean())} ± {fmt.format(v.std())}" if len(v) > 1 else fmt.format(v.mean())


def report(runs, front, ref, design: bool, title: str):
    """Print the tables for ``runs`` (dicts with budget, algorithm, seed, F, wall_s, cpu_s, evaluations,
    unique_evaluations); adds the metrics to each run; returns (union front, HV_sweep, HV_union)."""
    front = np.asarray(front, dtype=float)
    hv_sweep = hypervolume(front, ref)
    M = len(ref)
    if design:  # the best known front: sweep front + every final front
        allF = np.vstack([front] + [np.asarray(r["F"]).reshape(-1, M) for r in runs if len(r["F"])])
        union = np.unique(allF[nondominated(allF)], axis=0)
    else:
        union = front
    hv_union = hypervolume(union, ref)
    ideal, nadir = front.min(axis=0), front.max(axis=0)
    scale = np.where(nadir > ideal, nadir - ideal, 1.0)
    norm = lambda F: (np.asarray(F) - ideal) / scale  # noqa: E731
    rows = []
    for budget in sorted({r["budget"] for r in runs}):
        fronts = {}
        for algo in ALGOS_SPEC:
            rs = sorted((r for r in runs if r["budget"] == budget and r["algorithm"] == algo),
                        key=lambda r: r["seed"])
            if not rs:
                continue
            for r in rs:
                F = np.asarray(r["F"], dtype=float).reshape(-1, M)
                r["hv_fraction"] = hypervolume(F, ref) / hv_sweep if len(F) else 0.0
                r["hv_fraction_union"] = hypervolume(F, ref) / hv_union if len(F) else 0.0
                r["igd"] = igd(norm(F), norm(front)) if len(F) else math.inf
                r["igd_union"] = igd(norm(F), norm(union)) if len(F) else math.inf
            fronts[algo] = [np.asarray(r["F"], dtype=float) for r in rs]
            col = lambda k: [r[k] for r in rs]  # noqa: E731
            eps = [r["evaluations"] / r["cpu_s"] for r in rs]
            uniq = [r.get("unique_evaluations", r["evaluations"]) for r in rs]
            rows.append((budget, f"{algo} ({len(rs)})", _ms(col("hv_fraction")), _ms(col("hv_fraction_union")),
                         _ms(col("igd")), _ms(col("igd_union")), _ms(col("wall_s"), "{:.1f}"),
                         _ms(col("cpu_s"), "{:.1f}"), f"{np.mean(eps):,.1f}", f"{np.mean(uniq):,.0f}"))
        names = {"mogeo": "MOGEO", "mopso": "MOPSO", "nsga2": "NSGA-II", "nsga3": "NSGA-III"}
        for a, b in (("mopso", "mogeo"), ("mogeo", "mopso"), ("nsga2", "mogeo"), ("mogeo", "nsga2"),
                     ("nsga2", "mopso"), ("mopso", "nsga2")):
            if a in fronts and b in fronts:  # paired by seed
                pairs = [(A, B) for A, B in zip(fronts[a], fronts[b]) if len(A) and len(B)]
                rows.append((budget, f"C({names[a]},{names[b]})",
                             _ms([coverage(A, B) for A, B in pairs], "{:.2f}"), "", "", "", "", "", "", ""))
    head = ("budget", "algorithm (seeds)", "HV / HV_sweep", "HV / HV_union", "IGD (sweep)", "IGD (union)",
            "wall s", "CPU s", "evals/CPU s", "unique evals")
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
    line = lambda r: "  ".join(str(x).ljust(w) for x, w in zip(r, widths))  # noqa: E731
    print(f"{title} HV_sweep={hv_sweep:.6g} HV_union={hv_union:.6g} (union/sweep = {hv_union / hv_sweep:.4f}, "
          f"{len(front)} sweep / {len(union)} union points) ref={np.round(ref, 6).tolist()}")
    print(line(head))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print(line(r))
    print("C(A,B) = fraction of B weakly dominated by A; C(MOPSO,MOGEO) near 1 and C(MOGEO,MOPSO) near 0 "
          "mean MOGEO's designs are dominated by MOPSO's.")
    return union, hv_sweep, hv_union


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", choices=("design", "zdt1", "zdt2", "spec5"), default="design")
    ap.add_argument("--kci", choices=("off", "preset"), default="off",
                    help="design problem: KCI filter off (kci_min = 0) or the preset's kci_min (0.05)")
    ap.add_argument("--budgets", type=int, nargs="+", default=[500, 2_000, 10_000])
    ap.add_argument("--seeds", type=int, nargs="+", default=[5],
                    help="N (seeds 0..N-1) or, with several values, the seeds themselves")
    ap.add_argument("--population", type=int, default=50)
    ap.add_argument("--processes", type=int, default=1, help="unused (evaluation is in-process and memoised)")
    ap.add_argument("--sweep-n", type=int, default=60, help="sweep grid points per design variable")
    ap.add_argument("--sweep-json", help="reuse (or save) the sweep front in this file")
    ap.add_argument("--sample-n", type=int, default=4096, help="spec5: Sobol reference designs")
    ap.add_argument("--resolution", default="coarse", help="spec5: workspace grid (a name or JSON {n_h, n_phi})")
    ap.add_argument("--json", help="write the raw results (with every final front) to this file")
    ap.add_argument("--combine", nargs="+", metavar="JSON",
                    help="no runs: print the tables of these --json files together (one union front)")
    args = ap.parse_args(argv)

    if args.combine:
        data = [json.load(open(f)) for f in args.combine]
        runs = [r for d in data for r in d["results"]]
        d0 = data[0]
        report(runs, d0["sweep_front"], np.asarray(d0["ref"]), d0["args"]["problem"] in ("design", "spec5"),
               f"combined {args.combine}: problem={d0['args']['problem']} kci={d0['args'].get('kci')}")
        return

    seeds = list(range(args.seeds[0])) if len(args.seeds) == 1 else args.seeds
    problem, front, ref, info = make_problem(args)
    cache = getattr(problem, "cache", None)
    runs = []
    for budget in args.budgets:
        for seed in seeds:  # seed-major, so a stopped run holds whole seeds for every algorithm
            for algo in (ALGOS_SPEC if args.problem == "spec5" else ALGOS):
                n0 = len(cache) if cache is not None else 0
                c0 = time.process_time()
                res = run_optimizer(algo, problem, args.population, max_evaluations=budget, seed=seed)
                cpu = time.process_time() - c0  # this process's CPU time (evaluation is in-process)
                feas = res.feasible if res.feasible is not None else np.ones(len(res.F), bool)
                F = res.F[feas]
                runs.append({"budget": budget, "algorithm": algo, "seed": seed, "F": F.tolist(),
                             "X": res.X[feas].tolist(), "wall_s": res.wall_s, "cpu_s": cpu,
                             "evaluations": res.evaluations,
                             "unique_evaluations": (len(cache) - n0) if cache is not None else res.evaluations})
                if cache is not None:
                    cache.clear()  # every run pays for its own evaluations
                print(f"budget {budget} {algo} seed {seed}: {len(F)} points, "
                      f"HV/HV_sweep {hypervolume(F, ref) / hypervolume(front, ref) if len(F) else 0:.4f}, "
                      f"{res.wall_s:.1f} s wall, {cpu:.1f} s CPU, {runs[-1]['unique_evaluations']} unique",
                      file=sys.stderr, flush=True)
                if args.json:  # keep what is done if the run is stopped
                    _dump(args, info, ref, front, runs)
    union, hv_sweep, hv_union = report(runs, front, ref, args.problem in ("design", "spec5"),
                                       f"problem={args.problem} kci={args.kci} population={args.population} "
                                       f"seeds={seeds}")
    if args.json:
        _dump(args, info, ref, front, runs, union=union, hv_sweep=hv_sweep, hv_union=hv_union)


def _dump(args, info, ref, front, runs, **extra):
    with open(args.json, "w") as fh:
        json.dump({"args": vars(args), "command": " ".join(sys.argv), "info": info, "ref": list(map(float, ref)),
                   "sweep_front": np.asarray(front).tolist(), "results": runs,
                   **{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in extra.items()}},
                  fh, indent=1)


if __name__ == "__main__":
    main()
