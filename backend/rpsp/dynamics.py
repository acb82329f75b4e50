"""Dynamics of the 4RPSP+PS: body velocities, mass matrix, Coriolis and gravity terms, actuator forces.

Generalised coordinates are the Euler pose q = [h, φx, φy, φz]. Every body's velocity, angular velocity and
acceleration comes from jets pushed through :mod:`rpsp.geometry` (no hand-written Jacobian), and the
equations of motion are assembled by Kane's method (d'Alembert + virtual work), which equals the
Euler-Lagrange equations with Christoffel-symbol Coriolis terms (docs/model.md, "Energies, equations of
motion and actuator forces"; tested against finite differences of the Lagrangian):

    Q_k = Σ_bodies m·(a − g)·∂v/∂q̇_k + (I·ω̇ + ω × I·ω)·∂ω/∂q̇_k  =  M(q)·q̈ + c(q, q̇) + g(q)

Inertias are about each body's own mass centre, rotated from the local frame to the base frame (not shifted
to O: eqs. 40, 41, 50, 55 double count). Actuator forces by virtual work: F = J_s^{-T}·Q with J_s = ∂s/∂q.

Inverse dynamics computes its per-call data once (:class:`MotionData` from :func:`motion_data`: the dynamics
terms, the Jacobians with KCI and, on the numpy path, the kinematics of one geometry pass) and reads forces,
singularities and constraints from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from . import _fast
from ._jet import Jet, chunked
from .kinematics import (CONSTRAINT_NAMES, DET_FWD_NOISE, PoseData, as_poses, det_fwd_relative,
                         evaluate_constraints, jacobians, pose_data_from_geometry, relative_det_fwd)
from .trajectory import MAX_SAMPLES, Trajectory, check_times
from .geometry import (Geometry, angular_velocity_acceleration, geometry, leg_angular, pose_jets_euler,
                       pose_jets_twist)
from .model import Model, block_group_inertia

_Z = np.array([0.0, 0.0, 1.0])


@dataclass
class BodyState:
    """Translation of one body (or the 4 like bodies of the legs) along K curves through N poses."""

    name: str
    mass: float
    p: np.ndarray          # (N, [4,] 3) mass-centre position
    v: np.ndarray          # (K, N, [4,] 3) mass-centre velocity per curve
    a: np.ndarray | None   # (K, N, [4,] 3) acceleration per curve (None for first-order jets)
    w: np.ndarray | None   # (K, N, [4,] 3) angular velocity (None: the body does not rotate)
    leg: bool = False      # part of an RPSP leg (counts in P_trans, eq. 84)


@dataclass
class Rotor:
    """Rotation of a group of bodies that share an angular velocity: kinetic energy ½·w·(I·w).

    ``kind="spatial"``: w is a base-frame angular velocity (K, N, 3) and I a base-frame inertia (N, 3, 3).
    ``kind="axis"``: the 4 legs turn about their fixed R-joint axes e_i; w is the rate θ̇_i (K, N, 4) and
    I the scalar moment about e_i (exact for any inertia matrix: the leg frame's x axis is e_i, so only
    Ī[0, 0] enters, and the gyroscopic term e_i·(ω × I·ω) vanishes).
    """

    name: str
    kind: str
    w: np.ndarray | None
    wd: np.ndarray | None
    I: np.ndarray | float
    leg: bool

    def Iw(self, x: np.ndarray) -> np.ndarray:
        return _Iw(self.I, x) if self.kind == "spatial" else self.I * x

    def gyro(self, w0: np.ndarray, Iw0: np.ndarray) -> np.ndarray | float:
        return np.cross(w0, Iw0) if self.kind == "spatial" else 0.0


def _rot_inertia(Rb: np.ndarray, Ibar: np.ndarray) -> np.ndarray:
    """R·Ī·Rᵀ: a body's inertia about its mass centre, from its local frame to the base frame."""
    return np.matmul(np.matmul(Rb, Ibar), np.swapaxes(Rb, -1, -2))


def body_states(model: Model, h: Jet, R: Jet) -> tuple[list[BodyState], list[Rotor], "Geometry"]:
    """Motion of all 15 moving bodies along the curves of the pose jets (h, R).

    Returns the translating mass centres, the rotating groups and the geometry jets they came from.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        g = geometry(model, h, R)
        f = g.f
        C = g.C
        w_mp, wd_mp = angular_velocity_acceleration(R)
        w_leg, wd_leg = leg_angular(f)
        R0 = R.c0
        p_sc = C + R.lin(lambda X: X @ model.d_sc)
        p_pl = h.lin(lambda x: x[..., None] * _Z) - 0.5 * model.l_pl * _Z
        p_cyl = f * model.l_cyl + model.A
        p_pis = g.B - f * model.l_pis
    e = model.e
    rate = None if w_leg is None else np.einsum("...ij,ij->...i", w_leg, e)
    rate_d = None if wd_leg is None else np.einsum("...ij,ij->...i", wd_leg, e)

    def lin_st(name, m, pj, w, leg=False):
        return BodyState(name, m, pj.c0, pj.c1, pj.acc() if pj.order >= 2 else None, w, leg)

    def legwise(x):
        return None if x is None else np.broadcast_to(x[..., None, :], x.shape[:-1] + (4, 3))

    bodies = [
        lin_st("platform", model.m_mp, C, w_mp),
        lin_st("cabin", model.m_sc, p_sc, w_mp),
        lin_st("ps_leg", model.m_pl, p_pl, None),
        lin_st("cylinder", model.m_cyl, p_cyl, w_leg, leg=True),
        lin_st("piston", model.m_pis, p_pis, w_leg, leg=True),
        lin_st("block", model.m_bl, g.B, legwise(w_mp), leg=True),
    ]
    rotors = [
        Rotor("platform+cabin", "spatial", w_mp, wd_mp, _rot_inertia(R0, model.I_mp + model.I_sc), leg=False),
        Rotor("blocks", "spatial", w_mp, wd_mp, _rot_inertia(R0, block_group_inertia(model)), leg=True),
        Rotor("cylinders+pistons", "axis", rate, rate_d, float(model.I_cyl[0, 0] + model.I_pis[0, 0]), leg=True),
    ]
    return bodies, rotors, g


def _Iw(I: np.ndarray, w: np.ndarray) -> np.ndarray:
    """I·w for 3×3 inertias (..., 3, 3) and vectors (..., 3), written out (faster than einsum here)."""
    w0, w1, w2 = w[..., 0], w[..., 1], w[..., 2]
    return np.stack([I[..., i, 0] * w0 + I[..., i, 1] * w1 + I[..., i, 2] * w2 for i in range(3)], -1)


def _gram(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Σ over body axes of X[k]·Y[m]: X (K, N, ...), Y (L, N, ...) → (N, K, L)."""
    K, N = X.shape[:2]
    return np.matmul(X.reshape(K, N, -1).transpose(1, 0, 2), Y.reshape(Y.shape[0], N, -1).transpose(1, 2, 0))


def _proj(X: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Σ over body axes of X[k]·F: X (K, N, ...), F (N, ...) → (N, K)."""
    K, N = X.shape[:2]
    return (X.reshape(K, N, -1) * np.broadcast_to(F, X.shape[1:]).reshape(1, N, -1)).sum(axis=-1).T


def _per_pose(x: np.ndarray, N: int) -> np.ndarray:
    """Sum a per-body scalar field (N, [4]) to (N,)."""
    return x.reshape(N, -1).sum(axis=1)


@dataclass
class DynamicsTerms:
    """Equations of motion at N states, Euler coordinates. Forces in N, torques in N·m."""

    M: np.ndarray        # (N,4,4) mass matrix
    Q: np.ndarray        # (N,4) generalised force needed: M q̈ + c + g
    gravity: np.ndarray  # (N,4) g(q) = ∂U/∂q
    coriolis: np.ndarray  # (N,4) c(q, q̇) (Coriolis/centrifugal)
    J_s: np.ndarray      # (N,4,4) ∂s/∂q
    T: np.ndarray        # (N,) kinetic energy, J
    U: np.ndarray        # (N,) potential energy, J (zero at z = 0 for every mass centre)
    s: np.ndarray        # (N,4) strokes
    sd: np.ndarray       # (N,4) stroke rates


def dynamics_terms(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                   backend: str = "auto") -> DynamicsTerms:
    """M, c, g, Q = M·q̈ + c + g, J_s and the energies at N states (q, q̇, q̈), each (N, 4).

    ``backend="auto"`` runs the compiled twin in :mod:`rpsp._fast` when numba is available (tested equal to
    this numpy path, ``backend="numpy"``, to 1e-12); both assemble the same Kane equations.
    """
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    if _compiled(backend):
        M, Q, G, T, U, s, sd, J_s = _fast.dynamics_terms_fast(model, q, qd, qdd)
        coriolis = Q - np.einsum("nkl,nl->nk", M, qdd) - G
        return DynamicsTerms(M=M, Q=Q, gravity=G, coriolis=coriolis, J_s=J_s, T=T, U=U, s=s, sd=sd)
    return chunked(lambda a, b, c: _dynamics_terms(model, a, b, c), q.shape[0], q, qd, qdd)


def _compiled(backend: str) -> bool:
    """Whether ``backend`` ("auto", "numpy" or "numba") runs the compiled kernels (ValueError otherwise)."""
    if backend not in ("auto", "numpy", "numba"):
        raise ValueError(f"backend: must be 'auto', 'numpy' or 'numba', got {backend!r}")
    if backend == "numba" and not _fast.HAVE_NUMBA:
        raise ValueError("backend: numba is not installed")
    return backend != "numpy" and _fast.HAVE_NUMBA


def _dynamics_terms(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> DynamicsTerms:
    return _kane(model, q, qdd, *_motion_states(model, q, qd, qdd))


def _motion_states(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
                   ) -> tuple[list[BodyState], list[Rotor], Geometry]:
    """:func:`body_states` along curve 0 = the motion (q̇, q̈) and curves 1..4 = the unit Euler-coordinate
    rates (the Jacobian columns): the dynamics' one pass of the jets through the geometry."""
    N = q.shape[0]
    dirs = np.concatenate([qd[None], np.broadcast_to(np.eye(4)[:, None, :], (4, N, 4))], axis=0)
    acc = np.concatenate([qdd[None], np.zeros((4, N, 4))], axis=0)
    h, R = pose_jets_euler(q, dirs, acc)
    return body_states(model, h, R)


def _kane(model: Model, q: np.ndarray, qdd: np.ndarray, bodies: list[BodyState], rotors: list[Rotor],
          g_geo: Geometry) -> DynamicsTerms:
    """Kane's equations from the body motions of :func:`_motion_states`."""
    N = q.shape[0]
    M = np.zeros((N, 4, 4))
    Q = np.zeros((N, 4))
    G = np.zeros((N, 4))
    T = np.zeros(N)
    U = np.zeros(N)
    for b in bodies:
        J = b.v[1:]  # (4, N, [4,] 3): ∂v/∂q̇_k
        M += b.mass * _gram(J, J)
        Q += _proj(J, b.mass * (b.a[0] + model.g * _Z))  # m (a − g_vec), g_vec = −g·k
        G += b.mass * model.g * _proj(J[..., 2:3], np.ones(b.p.shape[:-1] + (1,)))
        T += 0.5 * b.mass * _per_pose(np.sum(b.v[0] ** 2, axis=-1), N)
        U += b.mass * model.g * _per_pose(b.p[..., 2], N)
    for r in rotors:
        W = r.w[1:]
        M += _gram(W, r.Iw(W))
        w0 = r.w[0]
        Iw0 = r.Iw(w0)
        Q += _proj(W, r.Iw(r.wd[0]) + r.gyro(w0, Iw0))
        T += 0.5 * _per_pose(w0 * Iw0, N)
    J_s = np.moveaxis(g_geo.s.c1[1:], 0, -1)
    sd = g_geo.s.c1[0]
    coriolis = Q - np.einsum("nkl,nl->nk", M, qdd) - G
    return DynamicsTerms(M=M, Q=Q, gravity=G, coriolis=coriolis, J_s=J_s, T=T, U=U, s=g_geo.s.c0, sd=sd)


@dataclass
class MotionData(PoseData):
    """:class:`rpsp.kinematics.PoseData` of N states (q, q̇, q̈) plus their equations of motion: the
    per-call data of inverse dynamics, read by :func:`actuator_forces` (``data.terms``),
    :func:`rpsp.kinematics.jacobians` and :func:`rpsp.kinematics.evaluate_constraints` (``data=``)."""

    terms: DynamicsTerms


def motion_data(model: Model, q, qd, qdd, backend: str = "auto") -> MotionData:
    """Dynamics terms, inverse kinematics and Jacobians with KCI at N states (q, q̇, q̈), each (N, 4).

    The pose jets go through the geometry once. With ``backend="numpy"`` (or without numba) everything is
    read from the dynamics' pass: its values are the kinematics, its coefficients along the unit Euler rates
    J_s and so the Jacobians. The compiled backend runs the Kane kernel of :mod:`rpsp._fast` (as
    :func:`dynamics_terms` does) and one first-order pass for the Jacobians; ``kin`` is then None and
    :func:`rpsp.kinematics.evaluate_constraints` takes eqs. 96c-f from its compiled kernel (keeping the
    kinematics would cost more than that kernel). The values equal those of the separate calls (tested).
    """
    q = as_poses(q)
    qd, qdd = (np.asarray(x, dtype=float).reshape(q.shape) for x in (qd, qdd))
    if _compiled(backend):
        return MotionData(q=q, kin=None, jac=jacobians(model, q), terms=dynamics_terms(model, q, qd, qdd, backend))
    return chunked(lambda a, b, c: _motion_data(model, a, b, c), q.shape[0], q, qd, qdd)


def _motion_data(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> MotionData:
    bodies, rotors, g = _motion_states(model, q, qd, qdd)
    terms = _kane(model, q, qdd, bodies, rotors, g)
    pd = pose_data_from_geometry(model, q, terms.J_s, g)
    return MotionData(q=q, kin=pd.kin, jac=pd.jac, terms=terms)


def mass_matrix(model: Model, q) -> np.ndarray:
    """M(q) (N, 4, 4) in Euler coordinates: T = ½·q̇ᵀ·M·q̇."""
    q = as_poses(q)
    z = np.zeros_like(q)
    return dynamics_terms(model, q, z, z).M


def gravity_vector(model: Model, q) -> np.ndarray:
    """g(q) = ∂U/∂q (N, 4): N for the heave row, N·m for the angle rows."""
    q = as_poses(q)
    z = np.zeros_like(q)
    return dynamics_terms(model, q, z, z).gravity


def nonlinear_effects(model: Model, q, qd) -> np.ndarray:
    """c(q, q̇) + g(q) (N, 4): the generalised force at q̈ = 0."""
    q = as_poses(q)
    return dynamics_terms(model, q, np.asarray(qd, dtype=float).reshape(q.shape), np.zeros_like(q)).Q


def energies(model: Model, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """Kinetic and potential energy (J) at N states."""
    q = as_poses(q)
    d = dynamics_terms(model, q, np.asarray(qd, dtype=float).reshape(q.shape), np.zeros_like(q))
    return d.T, d.U


def actuator_forces(terms: DynamicsTerms, backend: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """F = J_s^{-T}·Q (virtual work) and a per-state flag of a singular J_s (F = NaN there; singular where
    det J_s is not finite or |det J_s| ≤ 1e-12). ``backend="auto"`` runs the compiled twin in
    :mod:`rpsp._fast` when numba is available (the same LU with partial pivoting per state, tested equal to
    this numpy path, ``backend="numpy"``)."""
    if _compiled(backend):
        return _fast.actuator_forces_fast(terms.J_s, terms.Q)
    JT = np.swapaxes(terms.J_s, 1, 2)
    det = np.linalg.det(JT)
    ok = np.isfinite(det) & (np.abs(det) > 1e-12)
    F = np.full(terms.Q.shape, np.nan)
    if ok.any():
        F[ok] = np.linalg.solve(JT[ok], terms.Q[ok][..., None])[..., 0]
    return F, ~ok


# ---------------------------------------------------------------------------------------------------
# Inverse dynamics along a trajectory


#: A sample whose KCI falls below this is flagged as near-singular (forces there are not meaningful).
NEAR_SINGULAR_KCI = 1e-3


@dataclass
class InverseDynamicsResult:
    t: np.ndarray              # (n,) s
    q: np.ndarray              # (n, 4)
    qd: np.ndarray             # (n, 4)
    qdd: np.ndarray            # (n, 4)
    strokes: np.ndarray        # (n, 4) m
    stroke_rates: np.ndarray   # (n, 4) m/s
    forces: np.ndarray         # (n, 4) N (NaN at an exactly singular sample)
    powers: np.ndarray         # (n, 4) W, F_i·ṡ_i
    power_total: np.ndarray    # (n,) W, Σ F_i·ṡ_i = Q·q̇ (finite through singularities)
    energy: np.ndarray         # (n,) J, T + U
    kci: np.ndarray            # (n,)
    det_fwd: np.ndarray        # (n,)
    near_singular: np.ndarray  # (n,) bool, KCI < NEAR_SINGULAR_KCI
    singular_times: list[float]  # s, isolated type-II singular instants (det J_fwd = 0)
    violations: dict[str, list[list[float]]]  # constraint name → [[t_from, t_to], ...]
    power_max: float = 0.0
    power_min: float = 0.0
    force_max_abs: float = 0.0  # N, over samples that are not near-singular (NaN when every sample is)
    force_max_abs_reason: str | None = None  # why force_max_abs is NaN
    singular_intervals: list[list[float]] = field(default_factory=list)  # [[t_from, t_to], ...] s, singular throughout

    def to_dict(self) -> dict:
        def arr(x):
            return np.where(np.isfinite(x), x, np.nan).tolist()
        return {"t": self.t.tolist(), "q": self.q.tolist(), "strokes": self.strokes.tolist(),
                "stroke_rates": self.stroke_rates.tolist(), "forces": arr(self.forces),
                "powers": arr(self.powers), "power_total": self.power_total.tolist(),
                "power_max": self.power_max, "power_min": self.power_min, "force_max_abs": self.force_max_abs,
                "force_max_abs_reason": self.force_max_abs_reason,
                "kci": self.kci.tolist(), "near_singular": self.near_singular.tolist(),
                "singular_times": self.singular_times, "singular_intervals": self.singular_intervals,
                "violations": self.violations}


def _intervals(t: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    out: list[list[float]] = []
    if not mask.any():
        return out
    m = np.concatenate([[False], mask, [False]])
    starts = np.nonzero(m[1:] & ~m[:-1])[0]
    ends = np.nonzero(~m[1:] & m[:-1])[0] - 1
    return [[float(t[s]), float(t[e])] for s, e in zip(starts, ends)]


#: Two singular instants closer than this (s) are reported once (a root reached from both sides of a sample).
SINGULAR_MERGE_S = 1e-6


def _singular_scan(t: np.ndarray, rel: np.ndarray,
                   refine: Callable[[float, float], float]) -> tuple[list[float], list[list[float]]]:
    """Type-II singular instants and stretches from the relative det J_fwd ``rel`` at increasing times ``t``.

    |rel| ≤ DET_FWD_NOISE counts as zero (rounding noise flips its sign at random). A sign change between two
    samples is refined by ``refine(t_a, t_b)``; consecutive zero samples spanning more than SINGULAR_MERGE_S
    are a stretch [t_from, t_to] (singular throughout, no instants reported inside), a shorter run (or one
    zero sample) is an instant. Instants within SINGULAR_MERGE_S of each other are merged. NaN samples
    (undefined geometry) are skipped.
    """
    sgn = np.sign(rel)
    sgn[np.abs(rel) <= DET_FWD_NOISE] = 0.0
    times: list[float] = []
    intervals: list[list[float]] = []
    n = len(t)
    i = 0
    while i < n:
        if sgn[i] == 0:
            j = i
            while j + 1 < n and sgn[j + 1] == 0:
                j += 1
            if t[j] - t[i] > SINGULAR_MERGE_S:
                intervals.append([float(t[i]), float(t[j])])
            else:  # one sample, or a root finder's evaluations clustered on a crossing
                times.append(float(t[i + int(np.argmin(np.abs(rel[i:j + 1])))]))
            i = j + 1
            continue
        if i + 1 < n and sgn[i] * sgn[i + 1] < 0:
            times.append(float(refine(t[i], t[i + 1])))
        i += 1
    merged: list[float] = []
    for x in sorted(times):
        if not merged or x - merged[-1] > SINGULAR_MERGE_S:
            merged.append(x)
    return merged, intervals


def _trajectory_singularities(model: Model, trajectory: Trajectory, t: np.ndarray, rel: np.ndarray,
                              xtol: float) -> tuple[list[float], list[list[float]]]:
    def det_at(tt: float) -> float:
        return float(jacobians(model, trajectory(np.array([tt]))[0]).det_fwd[0])

    return _singular_scan(t, rel, lambda a, b: brentq(det_at, a, b, xtol=xtol))


def singular_instants(model: Model, trajectory: Trajectory, t: np.ndarray | None = None,
                      det_fwd: np.ndarray | None = None, xtol: float = 1e-7) -> list[float]:
    """Instants where det J_fwd changes sign along the trajectory (type-II singularities), to ``xtol`` s.

    Sign changes between consecutive samples are bracketed and refined by Brent's method on
    det J_fwd(q(t)); a sample where det J_fwd is zero (relative to its rows, at most DET_FWD_NOISE) is
    reported as is, and a stretch of such samples is left out (see :func:`inverse_dynamics`'s
    ``singular_intervals``). ``det_fwd`` is accepted for compatibility and ignored: the scan needs J_fwd.
    """
    t = trajectory.sample(2001) if t is None else check_times(t)
    jac = jacobians(model, trajectory(t)[0])
    return _trajectory_singularities(model, trajectory, t, relative_det_fwd(jac.J_fwd, jac.det_fwd), xtol)[0]


def inverse_dynamics(model: Model, trajectory: Trajectory, n_samples: int = 1001,
                     t: np.ndarray | None = None) -> InverseDynamicsResult:
    """Actuator forces, stroke rates and input powers along a trajectory (paper's eqs. 99-101, corrected).

    Forces by virtual work F = J_s^{-T}·Q (docs/model.md, errata of eqs. 68, 81, 99, 102). Singular
    instants (sign changes of det J_fwd) are located and reported, stretches where det J_fwd is zero
    throughout as ``singular_intervals``; samples with KCI < 1e-3 are flagged ``near_singular`` and left out
    of ``force_max_abs`` (NaN, with ``force_max_abs_reason``, when every sample is). Constraint violations
    along the path are reported as time intervals. ``t`` (or ``n_samples``) holds at most MAX_SAMPLES times;
    a trajectory whose q, q̇ or q̈ is not finite is a ``ValueError``.
    """
    if t is None:
        if not (2 <= int(n_samples) <= MAX_SAMPLES):
            raise ValueError(f"n_samples: must be in [2, {MAX_SAMPLES}], got {n_samples}")
        t = trajectory.sample(int(n_samples))
    t = check_times(t)
    q, qd, qdd = trajectory.evaluate(t)
    as_poses(q, "trajectory")
    data = motion_data(model, q, qd, qdd)
    terms, jac = data.terms, data.jac
    F, sing = actuator_forces(terms)
    powers = F * terms.sd
    p_total = np.einsum("ni,ni->n", terms.Q, qd)
    near = (jac.kci < NEAR_SINGULAR_KCI) | sing
    cons = evaluate_constraints(model, q, with_kci=True, data=data)
    violations = {name: _intervals(t, cons.violated[:, j]) for j, name in enumerate(CONSTRAINT_NAMES)
                  if cons.violated[:, j].any()}
    times, stretches = _trajectory_singularities(model, trajectory, t, relative_det_fwd(jac.J_fwd, jac.det_fwd),
                                                 1e-7)
    reason = None
    if (~near).any():
        force_max_abs = float(np.nanmax(np.abs(F[~near])))
    else:
        force_max_abs = math.nan
        reason = (f"every one of the {len(t)} samples is near-singular (KCI < {NEAR_SINGULAR_KCI} or J_s "
                  f"singular): the forces there are not meaningful, so there is no maximum to report")
    return InverseDynamicsResult(
        t=t, q=q, qd=qd, qdd=qdd, strokes=terms.s, stroke_rates=terms.sd, forces=F, powers=powers,
        power_total=p_total, energy=terms.T + terms.U, kci=jac.kci, det_fwd=jac.det_fwd, near_singular=near,
        singular_times=times, violations=violations,
        power_max=float(np.max(p_total)), power_min=float(np.min(p_total)),
        force_max_abs=force_max_abs, force_max_abs_reason=reason, singular_intervals=stretches)


# ---------------------------------------------------------------------------------------------------
# Forward dynamics


@dataclass
class ForwardDynamicsResult:
    t: np.ndarray            # (n,) s
    q: np.ndarray            # (n, 4)
    qd: np.ndarray           # (n, 4)
    q_reference: np.ndarray | None
    deviation: np.ndarray | None   # (n,) max |q − q_ref| over coordinates
    max_deviation: float | None
    success: bool
    message: str             # the integrator's message
    n_rhs: int
    singular_times: list[float] = field(default_factory=list)  # s, type-II singularities the motion crossed
    singular_intervals: list[list[float]] = field(default_factory=list)  # s, stretches singular throughout
    force_peak: float = math.nan      # N, max |F_i| over every force fed to the integrator (NaN: none finite)
    force_peak_t: float | None = None  # s, where force_peak was fed
    warning: str | None = None        # set when the replay is not physically meaningful past some instant
    reason: str | None = None         # why success is False


class _ForwardStop(Exception):
    """The integrator kept calling after the forces turned non-finite (a method that does not give up)."""


#: After the first non-finite force the right-hand side returns NaN, which makes the integrator shrink its
#: step until it gives up (DOP853: 241 such cheap calls in the mid-run test); this many abort it outright
#: (an implicit method may raise on the NaN instead: that ends the run the same way).
_MAX_CALLS_AFTER_NONFINITE = 20_000


def forward_dynamics(model: Model, forces_fn: Callable[[float], np.ndarray], q0, qd0, t_end: float,
                     t_start: float = 0.0, t_eval: np.ndarray | None = None,
                     reference: Trajectory | None = None, rtol: float = 1e-10, atol: float = 1e-12,
                     method: str = "DOP853") -> ForwardDynamicsResult:
    """Integrate M(q)·q̈ = J_sᵀ·F(t) − c(q, q̇) − g(q) from (q0, q̇0) with scipy's ``solve_ivp``.

    ``forces_fn(t) -> (4,)`` gives the actuator forces (N). With ``reference`` the result carries the
    deviation from it. The open-loop machine is unstable (the cabin's mass centre sits 1.1 m above the
    platform centre, an inverted pendulum; docs/model.md, "Forward dynamics"), so a replay of
    inverse-dynamics forces tracks its reference only for a second or two.

    Forces that are not finite (at ``t_start`` or during the integration) end the run at once with
    ``success = False`` and the ``reason``; the samples returned stop at the last accepted step. The
    instants where the simulated motion crosses a type-II singularity (det J_fwd changes sign) are returned
    as ``singular_times``, the largest force fed to the integrator as ``force_peak``, and a crossing sets
    ``warning``: near it the forces diverge like 1/(t − t_s) and the replay is not physically meaningful past
    the first crossing. ``t_eval`` holds at most MAX_SAMPLES times.
    """
    q0 = as_poses(q0, "q0")[0]
    qd0 = np.asarray(qd0, dtype=float).reshape(4)
    if not np.all(np.isfinite(qd0)):
        raise ValueError("qd0: must be finite")
    if not (np.isfinite(t_end) and t_end > t_start):
        raise ValueError(f"t_end: must be > t_start = {t_start}, got {t_end}")
    if t_eval is None:
        t_eval = np.linspace(t_start, t_end, 201)
    t_eval = check_times(t_eval, "t_eval")
    n_rhs = 0
    bad: dict | None = None  # the first non-finite evaluation
    after_bad = 0
    peak = [-1.0, None]

    def accel(tt, y):
        """(q̈, F, what is not finite or None) at state y and time tt."""
        q, qd = y[:4][None], y[4:][None]
        F = np.asarray(forces_fn(tt), dtype=float).reshape(4)
        if not np.all(np.isfinite(F)):
            return None, F, "forces"
        d = dynamics_terms(model, q, qd, np.zeros_like(q))
        tau = d.J_s[0].T @ F - d.Q[0]
        try:
            qdd = np.linalg.solve(d.M[0], tau)
        except np.linalg.LinAlgError:
            return None, F, "singular mass matrix"
        return (qdd, F, None) if np.all(np.isfinite(qdd)) else (None, F, "accelerations")

    def rhs(tt, y):
        nonlocal n_rhs, bad, after_bad
        n_rhs += 1
        if bad is not None:
            after_bad += 1
            if after_bad > _MAX_CALLS_AFTER_NONFINITE:
                raise _ForwardStop()
            return np.full(8, np.nan)
        qdd, F, what = accel(tt, y)
        if what is not None:
            bad = {"t": float(tt), "what": what, "F": F, "q": np.array(y[:4])}
            return np.full(8, np.nan)
        a = float(np.max(np.abs(F)))
        if a > peak[0]:
            peak[0], peak[1] = a, float(tt)
        return np.concatenate([y[4:], qdd])

    def stopped(t_done: float) -> str:
        F = ", ".join(f"{x:.6g}" for x in bad["F"])
        if bad["what"] == "forces":
            why = f"forces_fn returned non-finite forces [{F}] N at t = {bad['t']:.9g} s"
        elif bad["what"] == "singular mass matrix":
            why = (f"the mass matrix is singular to working precision at t = {bad['t']:.9g} s "
                   f"(pose q = [{', '.join(f'{x:.6g}' for x in bad['q'])}], forces [{F}] N)")
        else:
            why = (f"the accelerations are not finite at t = {bad['t']:.9g} s "
                   f"(pose q = [{', '.join(f'{x:.6g}' for x in bad['q'])}], forces [{F}] N)")
        return f"{why}; the integration stopped at t = {t_done:.9g} s"

    def result(t, q, qd, success, message, reason, times=(), stretches=()):
        q_ref = dev = None
        max_dev = None
        if reference is not None:
            q_ref = reference(t)[0]
            dev = np.abs(q - q_ref).max(axis=1)
            max_dev = float(dev.max()) if dev.size else 0.0
        warning = None
        if times:
            warning = (f"the motion crosses a type-II singularity (det J_fwd = 0) at t = "
                       f"{', '.join(f'{x:.6g}' for x in times)} s, where the actuator forces diverge (peak "
                       f"{peak[0]:.3g} N fed to the integrator at t = {peak[1]:.6g} s): the replay is not "
                       f"physically meaningful past t = {times[0]:.6g} s")
        elif stretches:
            warning = (f"the motion stays on a type-II singularity (det J_fwd = 0) over "
                       f"{', '.join(f'[{a:.6g}, {b:.6g}]' for a, b in stretches)} s: the replay is not "
                       f"physically meaningful past t = {stretches[0][0]:.6g} s")
        return ForwardDynamicsResult(
            t=t, q=q, qd=qd, q_reference=q_ref, deviation=dev, max_deviation=max_dev, success=success,
            message=message, n_rhs=n_rhs, singular_times=list(times), singular_intervals=list(stretches),
            force_peak=peak[0] if peak[1] is not None else math.nan, force_peak_t=peak[1], warning=warning,
            reason=reason)

    y0 = np.concatenate([q0, qd0])
    t_first = np.array([float(t_start)])
    # a NaN first derivative gives SciPy a NaN first step, and DOP853 then never returns: check it first
    _, F0, what = accel(t_start, y0)
    if what is not None:
        bad = {"t": float(t_start), "what": what, "F": F0, "q": q0}
        why = stopped(float(t_start))
        return result(t_first, q0[None], qd0[None], False, why, why)

    # the event function is called at every accepted step (and by SciPy's root finder on the step's
    # interpolant): it logs the relative det J_fwd of the simulated motion, whose sign changes are crossings
    log_t: list[float] = []
    log_rel: list[float] = []

    def det_event(tt, y):
        v = float(det_fwd_relative(model, y[:4])[0])
        log_t.append(float(tt))
        log_rel.append(v)
        return v

    try:
        sol = solve_ivp(rhs, (t_start, t_end), y0, method=method, t_eval=t_eval,
                        rtol=rtol, atol=atol, events=det_event)
    except (_ForwardStop, ValueError, np.linalg.LinAlgError):
        if bad is None:
            raise
        why = stopped(float(t_start))
        return result(t_first, q0[None], qd0[None], False, why, why)
    if len(sol.t):
        t_out, q, qd = np.asarray(sol.t), sol.y[:4].T, sol.y[4:].T
    else:  # not one accepted step
        t_out, q, qd = t_first, q0[None], qd0[None]
    success = bool(sol.success) and bad is None
    reason = None
    if bad is not None:
        reason = stopped(max(log_t) if log_t else float(t_start))
    elif not success:
        reason = f"the integrator failed: {sol.message}"
    times: list[float] = []
    stretches: list[list[float]] = []
    if log_t:
        order = np.argsort(np.asarray(log_t), kind="stable")
        lt, lr = np.asarray(log_t)[order], np.asarray(log_rel)[order]
        roots = np.asarray(sol.t_events[0]) if sol.t_events is not None else np.zeros(0)

        def refine(a: float, b: float) -> float:
            inside = roots[(roots >= a) & (roots <= b)]
            return float(inside[0]) if inside.size else 0.5 * (a + b)

        times, stretches = _singular_scan(lt, lr, refine)
    return result(t_out, q, qd, success, str(sol.message), reason, times, stretches)


def inverse_dynamics_forces_fn(model: Model, trajectory: Trajectory) -> Callable[[float], np.ndarray]:
    """F(t) of the inverse dynamics along ``trajectory``, evaluated exactly at any t (for forward replay)."""
    def fn(tt: float) -> np.ndarray:
        q, qd, qdd = trajectory(np.array([tt]))
        F, _ = actuator_forces(dynamics_terms(model, q, qd, qdd))
        return F[0]
    return fn


# ---------------------------------------------------------------------------------------------------
# Power transmitted to the legs (eq. 84) at constant twist


_PAIRS = [(i, j) for i in range(4) for j in range(i + 1, 4)]


def _power_directions(N: int) -> np.ndarray:
    """Unit basis directions then the 6 sums e_i + e_j: (10, N, 4)."""
    E = np.eye(4)
    dirs = [E[i] for i in range(4)] + [E[i] + E[j] for i, j in _PAIRS]
    return np.broadcast_to(np.array(dirs)[:, None, :], (10, N, 4))


def leg_power_tensor(model: Model, q, convention: str = "twist", backend: str = "auto") -> np.ndarray:
    """Symmetric S (N, 4, 4, 4) with P_trans(ν) = Σ S_ijk ν_i ν_j ν_k = dT_L/dt at constant velocity.

    T_L is the kinetic energy of the 12 leg bodies (cylinders, pistons, blocks; eq. 84). With
    ``convention="twist"`` ν = [ḣ, ω] is held constant (the default; docs/model.md, "The objectives");
    with ``"euler"`` the Euler rates q̇ are held constant (the paper's literal reading, not invariant under
    the design symmetry).
    ``backend="auto"`` uses the compiled kernel of :mod:`rpsp._fast` for the twist convention (tested equal
    to this numpy path, ``backend="numpy"``, to 1e-10).
    """
    q = as_poses(q)
    if convention not in ("twist", "euler"):
        raise ValueError(f"convention: must be 'twist' or 'euler', got {convention!r}")
    if backend not in ("auto", "numpy", "numba"):
        raise ValueError(f"backend: must be 'auto', 'numpy' or 'numba', got {backend!r}")
    if convention == "twist" and backend != "numpy" and _fast.HAVE_NUMBA:
        return _fast.leg_power_tensor_fast(model, q)
    if backend == "numba" and not _fast.HAVE_NUMBA:
        raise ValueError("backend: numba is not installed")
    return chunked(lambda qq: _leg_power_tensor(model, qq, convention), q.shape[0], q)


def _leg_power_tensor(model: Model, q: np.ndarray, convention: str) -> np.ndarray:
    N = q.shape[0]
    dirs = _power_directions(N)
    if convention == "twist":
        h, R = pose_jets_twist(q, dirs)
    elif convention == "euler":
        h, R = pose_jets_euler(q, dirs, None)
    else:
        raise ValueError(f"convention: must be 'twist' or 'euler', got {convention!r}")
    bodies, rotors, _ = body_states(model, h, R)
    T = np.zeros((N, 4, 4, 4))
    parts = [(b.mass * b.v[:4], b.a) for b in bodies if b.leg]
    parts += [(r.Iw(r.w[:4]), r.wd) for r in rotors if r.leg]
    for V, A in parts:
        # quadratic-form coefficients A_jk from accelerations along e_j and e_j + e_k
        Aq = np.empty((4, 4) + A.shape[1:])
        for j in range(4):
            Aq[j, j] = A[j]
        for p, (j, k) in enumerate(_PAIRS):
            Aq[j, k] = Aq[k, j] = 0.5 * (A[4 + p] - A[j] - A[k])
        Vf = V.reshape(4, N, -1).transpose(1, 0, 2)               # (N, i, x)
        Af = Aq.reshape(16, N, -1).transpose(1, 2, 0)             # (N, x, jk)
        T += np.matmul(Vf, Af).reshape(N, 4, 4, 4)
    # symmetrise over the 6 permutations
    S = (T + T.transpose(0, 1, 3, 2) + T.transpose(0, 2, 1, 3) + T.transpose(0, 2, 3, 1)
         + T.transpose(0, 3, 1, 2) + T.transpose(0, 3, 2, 1)) / 6.0
    return S


def leg_power(model: Model, q, nu, convention: str = "twist") -> np.ndarray:
    """P_trans(ν) (W) directly from the body motion at constant ν (N, 4): Σ m v·a + ω·I·ω̇ over leg bodies."""
    q = as_poses(q)
    nu = np.asarray(nu, dtype=float).reshape(q.shape)[None]
    if convention == "twist":
        h, R = pose_jets_twist(q, nu)
    else:
        h, R = pose_jets_euler(q, nu, None)
    bodies, rotors, _ = body_states(model, h, R)
    N = q.shape[0]
    P = np.zeros(N)
    for b in bodies:
        if b.leg:
            P += _per_pose(b.mass * np.sum(b.v[0] * b.a[0], axis=-1), N)
    for r in rotors:
        if r.leg:
            P += _per_pose(r.w[0] * r.Iw(r.wd[0]), N)
    return P


def leg_kinetic_energy(model: Model, q, nu, convention: str = "twist") -> np.ndarray:
    """T_L (J) of the 12 leg bodies at velocity ν (twist) or q̇ (euler)."""
    q = as_poses(q)
    nu = np.asarray(nu, dtype=float).reshape(q.shape)[None]
    h, R = pose_jets_twist(q, nu, order=1) if convention == "twist" else pose_jets_euler(q, nu, None, order=1)
    bodies, rotors, _ = body_states(model, h, R)
    N = q.shape[0]
    T = np.zeros(N)
    for b in bodies:
        if b.leg:
            T += 0.5 * b.mass * _per_pose(np.sum(b.v[0] ** 2, axis=-1), N)
    for r in rotors:
        if r.leg:
            T += 0.5 * _per_pose(r.w[0] * r.Iw(r.w[0]), N)
    return T
