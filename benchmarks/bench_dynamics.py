"""Poses per second of the core's kernels, single-threaded, on 100,000 poses.

    .venv/bin/python benchmarks/bench_dynamics.py [--n 100000] [--repeat 3] [--baseline REF [--after REF2] [--rounds 3]]

Prints inverse kinematics + constraints (eqs. 96c-g; KCI only where the others hold, as the workspace
evaluation does it, and KCI at every pose), Jacobians with KCI, full inverse dynamics (M, Coriolis, gravity,
actuator forces), the leg-power tensor of λ_pt, and λ_pt as the evaluation runs it (tensor and maximiser,
``maximise_power_at``) at the 11,540 feasible ``standard`` cell centres of (0.83, 0.46) without the KCI filter
(the poses of bench_objectives.py's λ_pt figure). Run it with OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 so the
figures are one core's; times are CPU seconds of the process (best of --repeat). With ``--baseline REF`` the
same measurements run alternately against the core of commit REF (a git worktree, benchmarks/_baseline.py)
and this tree's (or commit REF2's), ``--rounds`` times each, and the table gives both and the speed-up.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from rpsp.dynamics import actuator_forces, dynamics_terms, leg_power_tensor
from rpsp.kinematics import evaluate_constraints, inverse_kinematics, jacobians
from rpsp.model import make_model


def best_of(fn, repeat):
    """Best of ``repeat`` runs, in CPU seconds of this process (robust to other load on the machine;
    with one thread pinned it equals the wall time on an idle core)."""
    ts = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        ts.append(time.process_time() - t0)
    return min(ts)


def measure(n: int, repeat: int) -> dict:
    import rpsp
    rng = np.random.default_rng(0)
    model = make_model(0.83, 0.46)
    # poses drawn from the design's workspace box (h within the stroke limits, tilts within gamma_max)
    q = np.column_stack([rng.uniform(1.45, 2.2, n), rng.uniform(-0.7, 0.7, (n, 2)), rng.uniform(-1.2, 1.2, n)])
    qd, qdd = rng.normal(size=(n, 4)), rng.normal(size=(n, 4))
    evaluate_constraints(model, q[:2])  # compile or load the kernels outside the timings
    actuator_forces(dynamics_terms(model, q[:2], qd[:2], qdd[:2]))
    leg_power_tensor(model, q[:2])
    rows = []

    rows.append(("constraints eqs. 96c-g (KCI where the others hold)",
                 best_of(lambda: evaluate_constraints(model, q), repeat)))
    feas = evaluate_constraints(model, q).feasible.mean()
    rows.append(("constraints eqs. 96c-f (no KCI)",
                 best_of(lambda: evaluate_constraints(model, q, with_kci=False), repeat)))
    rows.append(("inverse kinematics: s, b, f, A, B, C, R arrays",
                 best_of(lambda: inverse_kinematics(model, q), repeat)))
    rows.append(("Jacobians J_inv, J_fwd, J_pm, J_s + KCI at every pose", best_of(lambda: jacobians(model, q), repeat)))

    def inv_dyn():
        actuator_forces(dynamics_terms(model, q, qd, qdd))

    rows.append(("inverse dynamics (M, Coriolis, gravity, forces)", best_of(inv_dyn, repeat)))
    m = min(n, 20_000)
    t_tensor = best_of(lambda: leg_power_tensor(model, q[:m]), repeat) * n / m
    rows.append(("leg-power tensor S (N,4,4,4) for lambda_pt", t_tensor))
    from rpsp.objectives import feasible_set
    from rpsp.objectives.power import maximise_power_at
    m0 = make_model(0.83, 0.46, params={"kci_min": 0.0})
    qf = feasible_set(m0, "standard").feasible_poses()
    maximise_power_at(m0, qf[:2])
    rows.append(("lambda_pt as evaluated (maximise_power_at, feasible poses)",
                 best_of(lambda: maximise_power_at(m0, qf), repeat) * n / len(qf)))
    return {"rpsp_path": str(Path(rpsp.__file__).resolve()), "n": n, "feasible": float(feas), "rows": rows,
            "lambda_poses": len(qf)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", default=None, help="a git commit to compare with, alternately in this run")
    ap.add_argument("--after", default=None, help="with --baseline: a commit instead of this working tree")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds per tree with --baseline")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.json:
        print(json.dumps(measure(args.n, args.repeat)))
        return
    n = args.n
    if args.baseline:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _baseline import alternate
        print(f"load average {os.getloadavg()[0]:.2f} at start")
        sha, label, before, after = alternate(Path(__file__).resolve(), ["--n", str(n), "--repeat", str(args.repeat)],
                                              args.baseline, args.rounds, args.after)
        tb = [min(r["rows"][i][1] for r in before) for i in range(len(before[0]["rows"]))]
        ta = [min(r["rows"][i][1] for r in after) for i in range(len(after[0]["rows"]))]
        print(f"{n} poses, design (0.83, 0.46); before = commit {sha[:10]}, after = {label}; poses/s, single thread; "
              f"lambda_pt at {before[0]['lambda_poses']} / {after[0]['lambda_poses']} feasible poses")
        print(f"{'kernel':58s} {'before':>12s} {'after':>12s} {'speed-up':>9s}")
        for (name, _), b, a in zip(after[0]["rows"], tb, ta):
            print(f"{name:58s} {n / b:12,.0f} {n / a:12,.0f} {b / a:8.2f}x")
        print(f"load average {os.getloadavg()[0]:.2f} at the end")
        return
    res = measure(n, args.repeat)
    print(f"{n} poses, design (0.83, 0.46), preset default; feasible fraction {res['feasible']:.3f}; single thread; "
          f"lambda_pt at {res['lambda_poses']} feasible poses")
    print(f"{'kernel':58s} {'cpu s':>8s} {'poses/s':>12s}")
    for name, t in res["rows"]:
        print(f"{name:58s} {t:8.3f} {n / t:12,.0f}")


if __name__ == "__main__":
    main()
