"""Kinematics and dynamics of a design spec, JSON-ready: inverse kinematics with the constraints, inverse
dynamics along a trajectory, and the open-loop forward replay of its forces. No physics here: every number
comes from ``rpsp``."""

from __future__ import annotations

import time
from itertools import compress

import numpy as np

from rpsp import dynamics
from rpsp import trajectory as tr
from rpsp.kinematics import evaluate_constraints
from rpsp.kinematics import inverse_kinematics as ik

from .errors import InvalidInput
from .jsonable import finite
from .specs import build_model, field_of


def inverse_kinematics_arrays(design: dict, poses) -> dict:
    """Inverse kinematics with the constraints at each pose, as numpy arrays (the API's fields in its order;
    :func:`rpsp_services.jsonable.dumps` encodes them without Python lists)."""
    model = build_model(design)
    q = np.asarray(poses, dtype=float).reshape(-1, 4)
    kin = ik(model, q)
    con = evaluate_constraints(model, q, kin=kin, with_kci=True)
    return {
        "strokes": kin.strokes,
        "slider_offsets": kin.slider_offsets,
        "kci": con.kci,
        "feasible": np.asarray(con.feasible, dtype=bool),
        "violations": [list(compress(con.names_all, row)) for row in np.asarray(con.violated).tolist()],
    }


def inverse_kinematics(design: dict, poses: list[list[float]]) -> dict:
    """:func:`inverse_kinematics_arrays` JSON-ready (lists, NaN and ±inf as ``None``)."""
    return finite(inverse_kinematics_arrays(design, poses))


def trajectory_of(traj: dict) -> tr.Trajectory:
    """A core :class:`rpsp.trajectory.Trajectory`: eq. 98, or the core's smooth spline through samples."""
    if traj["kind"] == "paper":
        return tr.paper_trajectory()
    try:
        return tr.spline_trajectory(traj["t"], traj["q"])
    except ValueError as exc:
        raise InvalidInput(("body", "trajectory", field_of(exc) or "t"), str(exc)) from exc


def inverse_dynamics_arrays(design: dict, traj: dict, n_samples: int) -> dict:
    """Inverse dynamics along a trajectory: the core's arrays and numbers by the API's field names (encode
    with :func:`rpsp_services.jsonable.dumps`)."""
    model = build_model(design)
    r = dynamics.inverse_dynamics(model, trajectory_of(traj), n_samples=int(n_samples))
    keys = ("t", "q", "stroke_rates", "forces", "powers", "power_total", "power_max", "power_min",
            "singular_times", "singular_intervals", "strokes", "kci", "near_singular", "force_max_abs",
            "force_max_abs_reason")
    out = {k: getattr(r, k) for k in keys if hasattr(r, k)}
    out["violations"] = {str(k): [list(iv) for iv in v] for k, v in (r.violations or {}).items()}
    return out


def inverse_dynamics(design: dict, traj: dict, n_samples: int) -> dict:
    """:func:`inverse_dynamics_arrays` JSON-ready (lists, NaN and ±inf as ``None``)."""
    return finite(inverse_dynamics_arrays(design, traj, n_samples))


def forward_dynamics(design: dict, traj: dict, t_end: float, n_samples: int, max_wall_s: float = 10.0) -> dict:
    """Replay the inverse-dynamics forces open-loop from the trajectory's initial state over [t0, t0+t_end].

    The integration is stopped after ``max_wall_s`` seconds of wall time (a stiff or exploding motion can
    make the adaptive integrator crawl): the answer is ``success: false`` with the samples reached and a
    ``reason`` naming ``max_forward_wall_s``, never a hung request.
    Non-finite forces (a trajectory on a singular pose) end it at once with ``success: false`` and the
    ``reason``; a crossed type-II singularity is reported in ``singular_times`` and ``warning``, with the
    peak force fed to the integrator (``force_peak``, N).
    """
    model = build_model(design)
    trj = trajectory_of(traj)
    t0 = float(trj.t_start)
    t1 = min(t0 + float(t_end), float(trj.t_end))
    q0, qd0, _ = trj(np.array([t0]))
    t_eval = np.linspace(t0, t1, int(n_samples))
    forces = dynamics.inverse_dynamics_forces_fn(model, trj)
    deadline = time.monotonic() + float(max_wall_s)
    over = {"t": None}

    def forces_fn(tt):
        if time.monotonic() > deadline:  # out of budget: NaN forces stop the core's integration at once
            over["t"] = over["t"] if over["t"] is not None else float(np.ravel(tt)[0])
            return np.full(4, np.nan)
        return forces(tt)

    r = dynamics.forward_dynamics(model, forces_fn, q0[0], qd0[0], t1, t_start=t0, t_eval=t_eval,
                                  reference=trj)
    if over["t"] is not None:
        r.success = False
        r.reason = (f"stopped at t = {over['t']:.6g} s: the simulation did not finish within the server limit "
                    f"max_forward_wall_s = {max_wall_s} s of computation (a stiff or exploding motion); the "
                    f"samples up to there are returned; shorten t_end or check the parameters")
    return {"t": finite(r.t), "q": finite(r.q), "q_reference": finite(r.q_reference),
            "max_deviation": finite(r.max_deviation), "deviation": finite(r.deviation),
            "success": bool(r.success), "message": str(r.message), "reason": r.reason, "warning": r.warning,
            "singular_times": finite(list(r.singular_times)), "singular_intervals": finite(r.singular_intervals),
            "force_peak": finite(r.force_peak), "force_peak_t": finite(r.force_peak_t)}
