"""Inverse and forward kinematics, constraints (eqs. 96c-g), Jacobians and KCI, vectorised over poses.

All functions accept ``q`` of shape ``(N, 4)`` (or ``(4,)``, treated as N = 1) with rows
``[h (m), φx, φy, φz (rad)]`` and return arrays with a leading N.

:class:`PoseData` is the per-call data of a set of poses (Pinocchio's ``Data``): one pass of the pose jets
through the geometry gives the inverse kinematics and the Jacobians with the KCI, which
:func:`inverse_kinematics`, :func:`jacobians` and :func:`evaluate_constraints` then read (``data=``) instead
of recomputing them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _fast
from ._jet import chunked
from .geometry import (K_AXIS, Geometry, euler_rate_matrix, geometry, pose_jets_euler)
from .model import Model

#: Names of the constraints evaluated per pose, in the column order of ``Constraints.violated``.
CONSTRAINT_NAMES: tuple[str, ...] = (
    "slider_undefined",  # r_i·e_i <= 0: the block cannot reach the R joint's plane
    "stroke_min", "stroke_max",  # eq. 96c
    "slider_min", "slider_max",  # eq. 96f
    "platform_tilt",  # eq. 96d: angle(k, k_mp) <= gamma_max
    "joint_angle",  # eq. 96e: angle(f_i, k_mp) <= gamma_max
    "kci",  # eq. 96g
)

#: Euler-angle domain: φy must stay away from ±π/2 (Euler-rate singularity).
PHI_Y_LIMIT = np.pi / 2 - 1e-6
#: Poses whose J_s_twist has KCI below this are reported as singular (forward kinematics flags such a
#: solution: the strokes do not determine the pose there). At alpha = pi/4, untilted, the KCI is rounding
#: noise (3.4e-17, 4.5e-32 and 1.2e-16 at the three solutions of the forward-kinematics test).
SINGULAR_KCI = 1e-9
#: |det J_fwd| / prod_i |row_i of J_fwd| (Hadamard's bound, so in [0, 1]) at or below this is rounding noise,
#: i.e. a singular pose: it is 4e-16 at most along an untilted path of (0.7, pi/4), and 1.75e-10 at least
#: over 20,000 random poses (h in [1.6, 2.1] m, angles in [-0.5, 0.5] rad) of (0.83, 0.46).
DET_FWD_NOISE = 1e-12
#: Forward kinematics damps J^T J with max(damping, this * ||J^T J||_F): the fixed 1e-9 alone vanishes in
#: rounding when ||J^T J||_F is large (2.1e9 and 1.2e8 at two far starts that raised LinAlgError). Poses
#: meeting eqs. 96c-f have ||J^T J||_F <= 9.3 (the five Table I designs, 200,000 random poses), far below
#: the 1000 where this term would exceed 1e-9, so solves there are unchanged bit for bit.
FK_RELATIVE_DAMPING = 1e-12


def as_poses(q, name: str = "q") -> np.ndarray:
    """Validate and return poses as a float array of shape (N, 4)."""
    arr = np.asarray(q, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name}: poses must have shape (N, 4) as [h, phi_x, phi_y, phi_z], got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise ValueError(f"{name}: pose {bad} contains NaN or inf")
    if np.any(arr[:, 0] <= 0):
        bad = int(np.argmax(arr[:, 0] <= 0))
        raise ValueError(f"{name}: pose {bad} has h = {arr[bad, 0]} m; the heave must be > 0")
    if np.any(np.abs(arr[:, 2]) >= PHI_Y_LIMIT):
        bad = int(np.argmax(np.abs(arr[:, 2]) >= PHI_Y_LIMIT))
        raise ValueError(f"{name}: pose {bad} has |phi_y| >= pi/2 (Euler-angle singularity of eq. 4)")
    return arr


@dataclass
class Kinematics:
    """Inverse kinematics at N poses (eqs. 1-5). Lengths in m; directions are unit vectors."""

    q: np.ndarray               # (N, 4)
    strokes: np.ndarray         # (N, 4) s_i
    slider_offsets: np.ndarray  # (N, 4) b_i (NaN where undefined: r_i·e_i <= 0)
    f: np.ndarray               # (N, 4, 3) leg directions
    A: np.ndarray               # (4, 3) R-joint centres
    B: np.ndarray               # (N, 4, 3) spherical-joint centres
    C: np.ndarray               # (N, 3) platform centre
    R: np.ndarray               # (N, 3, 3) platform rotation
    r: np.ndarray               # (N, 4, 3) passive P-joint axes
    re: np.ndarray              # (N, 4) r_i·e_i
    defined: np.ndarray         # (N,) every b_i defined


def _kin_from_geometry(model: Model, q: np.ndarray, g: Geometry) -> Kinematics:
    defined_i = g.re.c0 > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        b = np.where(defined_i, g.b.c0, np.nan)
        s = np.where(defined_i, g.s.c0, np.nan)
        f = np.where(defined_i[..., None], g.f.c0, np.nan)
        B = np.where(defined_i[..., None], g.B.c0, np.nan)
    return Kinematics(q=q, strokes=s, slider_offsets=b, f=f, A=model.A, B=B, C=g.C.c0, R=g.R.c0, r=g.r.c0,
                      re=g.re.c0, defined=defined_i.all(axis=1))


def inverse_kinematics(model: Model, q, data: "PoseData | None" = None) -> Kinematics:
    """Strokes, slider offsets, leg directions and points at N poses (read from ``data`` when it holds them)."""
    if data is not None and data.kin is not None:
        return data.kin
    q = as_poses(q)
    return chunked(lambda qq: _inverse_kinematics(model, qq), q.shape[0], q, chunk=8192)


def _inverse_kinematics(model: Model, q: np.ndarray) -> Kinematics:
    h, R = pose_jets_euler(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = geometry(model, h, R)
    return _kin_from_geometry(model, q, g)


@dataclass
class Jacobians:
    """Velocity maps at N poses. ν = [ḣ, ω] is the twist (base-frame ω), q̇ the Euler rates."""

    J_inv: np.ndarray      # (N,4,4) eq. 7a: J_inv·ṡ = J_fwd·ν
    J_fwd: np.ndarray      # (N,4,4) eq. 7b
    J_pm: np.ndarray       # (N,4,4) eq. 10: ν = J_pm·ṡ (NaN rows where singular)
    J_s: np.ndarray        # (N,4,4) ∂s/∂q (Euler coordinates): ṡ = J_s·q̇
    J_s_twist: np.ndarray  # (N,4,4) ṡ = J_s_twist·ν
    E: np.ndarray          # (N,3,3) ω = E·φ̇
    kci: np.ndarray        # (N,) σ_min/σ_max of J_pm (0 at singular poses)
    det_fwd: np.ndarray    # (N,) det J_fwd (sign changes mark type-II singularities)


def euler_rates_to_twist(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """ν = [ḣ, E·φ̇] for Euler rates q̇ (N, 4)."""
    E = euler_rate_matrix(q[:, 1:4])
    return np.concatenate([qd[:, :1], (E @ qd[:, 1:4, None])[..., 0]], axis=1)


def _twist_map(E: np.ndarray) -> np.ndarray:
    """T with q̇ = T·ν: blockdiag(1, E⁻¹), shape (N, 4, 4)."""
    N = E.shape[0]
    T = np.zeros((N, 4, 4))
    T[:, 0, 0] = 1.0
    T[:, 1:, 1:] = np.linalg.inv(E)
    return T


def kci_from_matrix(J: np.ndarray) -> np.ndarray:
    """σ_min/σ_max of a batch of square matrices (0 where not finite)."""
    finite = np.all(np.isfinite(J), axis=(-1, -2))
    Jf = np.where(finite[..., None, None], J, 0.0)
    sv = np.linalg.svd(Jf, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = sv[..., -1] / sv[..., 0]
    return np.where(finite & np.isfinite(k), k, 0.0)


def stroke_jacobian(model: Model, q: np.ndarray) -> tuple[np.ndarray, Geometry]:
    """J_s = ∂s/∂q (N, 4, 4) from first-order jets along the four Euler coordinates."""
    N = q.shape[0]
    basis = np.broadcast_to(np.eye(4)[:, None, :], (4, N, 4))
    h, R = pose_jets_euler(q, basis, order=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = geometry(model, h, R)
    # g.s.c1: (K=4 directions, N, 4 legs) → J_s[n, leg, coord]
    return np.moveaxis(g.s.c1, 0, -1), g


def jacobians(model: Model, q, data: "PoseData | None" = None) -> Jacobians:
    """J_inv, J_fwd (eq. 7), J_pm (eq. 10, twist form), J_s, J_s_twist, KCI and det J_fwd at N poses (read
    from ``data`` when given)."""
    if data is not None:
        return data.jac
    q = as_poses(q)
    return chunked(lambda qq: _jacobians(model, qq), q.shape[0], q)


def _forward_jacobian(u: np.ndarray, r: np.ndarray, b: np.ndarray) -> np.ndarray:
    """J_fwd of eq. 7b from u_i = (e_i × f_i) × r_i, the P-joint axes r_i and the slider offsets b_i."""
    return np.concatenate([u[..., 2:3], b[..., None] * np.cross(r, u)], axis=-1)


def relative_det_fwd(J_fwd: np.ndarray, det_fwd: np.ndarray | None = None) -> np.ndarray:
    """det J_fwd / ∏ |rows of J_fwd| (N,): scale-free, in [−1, 1]; |value| ≤ DET_FWD_NOISE is a singular pose
    (NaN where J_fwd is not finite)."""
    det = np.linalg.det(J_fwd) if det_fwd is None else det_fwd
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = det / np.prod(np.linalg.norm(J_fwd, axis=-1), axis=-1)
    return np.where(np.isfinite(rel), rel, np.where(np.isfinite(det), 0.0, np.nan))


def _cross3(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x × y on the last axis, written out (np.cross costs more than the rest on a single pose)."""
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    y0, y1, y2 = y[..., 0], y[..., 1], y[..., 2]
    return np.stack([x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0], -1)


def det_fwd_relative(model: Model, q: np.ndarray) -> np.ndarray:
    """:func:`relative_det_fwd` at N poses (N, 4), from the positions alone (no KCI, no validation: NaN
    where the geometry is undefined). Written out for the event function of a forward integration, which
    calls it at every step: the formulas of :mod:`rpsp.geometry` (R = Rz·Ry·Rx, b_i = a/(r_i·e_i),
    B_i = h·k + b_i·r_i) without jets."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        sx, cx = np.sin(q[:, 1]), np.cos(q[:, 1])
        sy, cy = np.sin(q[:, 2]), np.cos(q[:, 2])
        sz, cz = np.sin(q[:, 3]), np.cos(q[:, 3])
        # columns of R applied to r_mp,i = (x, y, 0): r_i = x·R[:, 0] + y·R[:, 1]
        R0 = np.stack([cz * cy, sz * cy, -sy], -1)
        R1 = np.stack([cz * sy * sx - sz * cx, sz * sy * sx + cz * cx, cy * sx], -1)
        rmp = model.r_mp
        r = rmp[None, :, 0, None] * R0[:, None, :] + rmp[None, :, 1, None] * R1[:, None, :]
        e = np.broadcast_to(model.e, r.shape)
        re = np.sum(r * e, axis=-1)
        b = np.where(re > 1e-12, model.a / re, np.nan)
        d = b[..., None] * r - model.a * e
        d[..., 2] += q[:, 0:1]
        f = d / np.sqrt(np.sum(d * d, axis=-1, keepdims=True))
        u = _cross3(_cross3(e, f), r)
        J = np.concatenate([u[..., 2:3], b[..., None] * _cross3(r, u)], axis=-1)
    finite = np.all(np.isfinite(J), axis=(-1, -2))
    out = np.full(q.shape[0], np.nan)
    if finite.any():
        out[finite] = relative_det_fwd(J[finite])
    return out


def _jacobians(model: Model, q: np.ndarray) -> Jacobians:
    J_s, g = stroke_jacobian(model, q)
    return _jacobians_from_geometry(model, q, J_s, g)


def _jacobians_from_geometry(model: Model, q: np.ndarray, J_s: np.ndarray, g: Geometry) -> Jacobians:
    """:class:`Jacobians` from J_s = ∂s/∂q (N, 4, 4) and the positions of a geometry pass at the same poses
    (the leg directions, P-joint axes and slider offsets: the jets' values)."""
    E = euler_rate_matrix(q[:, 1:4])
    J_s_twist = J_s @ _twist_map(E)
    e = model.e
    f, r, b = g.f.c0, g.r.c0, g.b.c0
    u = np.cross(np.cross(np.broadcast_to(e, f.shape), f), r)  # (e_i × f_i) × r_i
    d = np.einsum("nij,nij->ni", u, f)  # eq. 8
    J_inv = np.zeros(q.shape[:1] + (4, 4))
    J_inv[:, range(4), range(4)] = d
    J_fwd = _forward_jacobian(u, r, b)
    det_fwd = np.linalg.det(J_fwd)
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = np.abs(det_fwd) > 1e-14
        J_pm = np.full_like(J_fwd, np.nan)
        if ok.any():
            J_pm[ok] = np.linalg.solve(J_fwd[ok], J_inv[ok])
    kci = kci_from_matrix(J_s_twist)
    return Jacobians(J_inv=J_inv, J_fwd=J_fwd, J_pm=J_pm, J_s=J_s, J_s_twist=J_s_twist, E=E, kci=kci,
                     det_fwd=det_fwd)


def kci(model: Model, q) -> np.ndarray:
    """Kinematic conditioning index σ_min/σ_max of J_PM (= that of J_PM⁻¹ = J_s_twist) at N poses."""
    return jacobians(model, q).kci


@dataclass
class PoseData:
    """What one pass of the pose jets through the geometry gives at N poses (cf. Pinocchio's ``Data``).

    Built once per call by :func:`pose_data` (or :func:`rpsp.dynamics.motion_data`, which adds the dynamics
    terms of the same states); pass it as ``data=`` to :func:`inverse_kinematics`,
    :func:`jacobians` and :func:`evaluate_constraints`, which then read it (no second geometry pass, the
    KCI computed once).
    """

    q: np.ndarray            # (N, 4) the poses
    kin: Kinematics | None   # the jets' values (None where compiled kernels stand in: see MotionData)
    jac: Jacobians           # from their first-order coefficients along the Euler coordinates (KCI everywhere)


def pose_data(model: Model, q) -> PoseData:
    """:class:`PoseData` at N poses: one geometry pass of first-order jets along the Euler coordinates."""
    q = as_poses(q)
    return chunked(lambda qq: _pose_data(model, qq), q.shape[0], q)


def _pose_data(model: Model, q: np.ndarray) -> PoseData:
    return pose_data_from_geometry(model, q, *stroke_jacobian(model, q))


def pose_data_from_geometry(model: Model, q: np.ndarray, J_s: np.ndarray, g: Geometry) -> PoseData:
    """:class:`PoseData` from a geometry pass that has already run at poses q (N, 4), e.g. the dynamics' one:
    its values ``g`` and J_s = ∂s/∂q (N, 4, 4) from its first-order coefficients."""
    return PoseData(q=q, kin=_kin_from_geometry(model, q, g), jac=_jacobians_from_geometry(model, q, J_s, g))


@dataclass
class Constraints:
    feasible: np.ndarray     # (N,) bool
    violated: np.ndarray     # (N, K) bool, columns CONSTRAINT_NAMES
    kci: np.ndarray          # (N,) (NaN when not evaluated)
    tilt: np.ndarray         # (N,) angle(k, k_mp) in rad
    joint_angle: np.ndarray  # (N, 4) angle(f_i, k_mp) in rad
    names_all: tuple[str, ...] = field(default=CONSTRAINT_NAMES)

    def names(self, i: int) -> list[str]:
        return [n for n, v in zip(self.names_all, self.violated[i]) if v]


def evaluate_constraints(model: Model, q, kin: Kinematics | None = None, with_kci: bool = True,
                         data: PoseData | None = None) -> Constraints:
    """Evaluate eqs. 96c-g at N poses. KCI is computed only where every other constraint holds.

    Without kinematics (``kin``, or ``data.kin``) the compiled kernel of :mod:`rpsp._fast` evaluates
    eqs. 96c-f when numba is available (tested equal to this numpy path, which runs on given kinematics or
    without numba). With ``data`` (:class:`PoseData` of these poses) its KCI is read, not recomputed (and
    still reported only where every other constraint holds).
    """
    q = as_poses(q)
    N = q.shape[0]
    kci_all = None
    if data is not None:
        kin = data.kin if data.kin is not None else kin
        kci_all = data.jac.kci
    if kin is None and _fast.HAVE_NUMBA:
        V7, tilt, joint = _fast.constraints_fast(model, q)
        V = np.zeros((N, len(CONSTRAINT_NAMES)), dtype=bool)
        V[:, :7] = V7
        return _with_kci(model, q, V, tilt, joint, with_kci, kci_all)
    kin = inverse_kinematics(model, q) if kin is None else kin
    V = np.zeros((N, len(CONSTRAINT_NAMES)), dtype=bool)
    undefined = ~(kin.re > 1e-12)
    s, b = kin.strokes, kin.slider_offsets
    with np.errstate(invalid="ignore"):
        V[:, 0] = undefined.any(axis=1)
        V[:, 1] = (s < model.s_min).any(axis=1)
        V[:, 2] = (s > model.s_max).any(axis=1)
        V[:, 3] = (b < model.b_min).any(axis=1)
        V[:, 4] = (b > model.b_max).any(axis=1)
        k_mp = kin.R[:, :, 2]
        # angle > γ ⟺ cos(angle) < cos γ (the compiled kernel tests the same cosines)
        cos_g = math.cos(model.gamma_max)
        ct = np.clip(k_mp @ K_AXIS, -1.0, 1.0)
        tilt = np.arccos(ct)
        V[:, 5] = ct < cos_g
        cosj = np.clip(np.einsum("nij,nj->ni", kin.f, k_mp), -1.0, 1.0)
        joint = np.arccos(cosj)
        V[:, 6] = ~(cosj >= cos_g).all(axis=1)
    return _with_kci(model, q, V, tilt, joint, with_kci, kci_all)


def _with_kci(model: Model, q: np.ndarray, V: np.ndarray, tilt: np.ndarray, joint: np.ndarray,
              with_kci: bool, kci_all: np.ndarray | None = None) -> Constraints:
    """The KCI column of V where eqs. 96c-f hold: from ``kci_all`` (N,) when given, else computed there."""
    N = q.shape[0]
    kci_vals = np.full(N, np.nan)
    if with_kci:
        ok = ~V[:, :7].any(axis=1)
        if ok.any():
            if kci_all is not None:
                kci_vals[ok] = kci_all[ok]
            else:
                kci_vals[ok] = _fast.kci_fast(model, q[ok]) if _fast.HAVE_NUMBA else jacobians(model, q[ok]).kci
            V[ok, 7] = kci_vals[ok] < model.kci_min
    return Constraints(feasible=~V.any(axis=1), violated=V, kci=kci_vals, tilt=tilt, joint_angle=joint)


#: What each constraint's slack is divided by (see :func:`constraint_slacks`), in the order of
#: CONSTRAINT_NAMES.
SLACK_SCALES: dict[str, str] = {
    "slider_undefined": "1 (r_i·e_i is a cosine: the P-joint axis against the R-joint axis)",
    "stroke_min": "s_max - s_min", "stroke_max": "s_max - s_min",
    "slider_min": "b_max - b_min", "slider_max": "b_max - b_min",
    "platform_tilt": "gamma_max", "joint_angle": "gamma_max",
    "kci": "kci_min (1 when kci_min = 0)",
}
#: r_i·e_i at or below this leaves b_i = a/(r_i·e_i) undefined (the test of :func:`inverse_kinematics`).
SLIDER_DEFINED_MIN = 1e-12


def constraint_slacks(model: Model, kin: Kinematics, cons: Constraints) -> np.ndarray:
    """Normalised slack of every constraint of eqs. 96c-g at N poses, shape (N, K), columns CONSTRAINT_NAMES:
    ≥ 0 where the constraint holds, < 0 exactly where ``cons.violated`` flags it.

    Each is the distance to the limit over a scale (:data:`SLACK_SCALES`), the worst leg for per-leg
    constraints: ``slider_undefined`` min_i r_i·e_i − 1e-12; ``stroke_min`` min_i (s_i − s_min)/(s_max − s_min),
    ``stroke_max`` min_i (s_max − s_i)/(s_max − s_min); ``slider_min``/``slider_max`` the same with b_i and
    [b_min, b_max]; ``platform_tilt`` (γ_max − tilt)/γ_max; ``joint_angle`` min_i (γ_max − angle_i)/γ_max;
    ``kci`` (KCI − kci_min)/kci_min (KCI itself when kci_min = 0). A slack is NaN where its constraint is not
    evaluated: a leg whose b_i is undefined (then ``slider_undefined`` is negative) and the KCI where another
    constraint fails (as ``cons.kci``). ``kin`` and ``cons`` are the same poses' :func:`inverse_kinematics`
    and :func:`evaluate_constraints`; the flags are the authority: within rounding of a limit (the angles
    are tested as cosines) a slack whose sign disagrees with its flag is set to −tiny or 0, so
    "every slack ≥ 0" ⟺ ``cons.feasible`` holds bit for bit.
    """
    V = np.asarray(cons.violated, dtype=bool)
    N = V.shape[0]
    out = np.full((N, len(CONSTRAINT_NAMES)), np.nan)
    ds = model.s_max - model.s_min
    db = model.b_max - model.b_min
    g = model.gamma_max
    s, b = kin.strokes, kin.slider_offsets

    def worst(x: np.ndarray) -> np.ndarray:
        bad = np.all(np.isnan(x), axis=1)
        with np.errstate(invalid="ignore"):
            return np.where(bad, np.nan, np.nanmin(np.where(bad[:, None], 0.0, x), axis=1))

    with np.errstate(invalid="ignore"):
        out[:, 0] = np.min(kin.re, axis=1) - SLIDER_DEFINED_MIN
        out[:, 1] = worst((s - model.s_min) / ds)
        out[:, 2] = worst((model.s_max - s) / ds)
        out[:, 3] = worst((b - model.b_min) / db)
        out[:, 4] = worst((model.b_max - b) / db)
        out[:, 5] = (g - cons.tilt) / g
        out[:, 6] = worst((g - cons.joint_angle) / g)
        k = cons.kci
        out[:, 7] = (k - model.kci_min) / model.kci_min if model.kci_min > 0 else k
        tiny = np.finfo(float).tiny
        fixed = np.where(V, np.minimum(out, -tiny), np.maximum(out, 0.0))
    return np.where(np.isnan(out), np.nan, fixed)


@dataclass
class ForwardKinematicsResult:
    q: np.ndarray          # (N, 4)
    converged: np.ndarray  # (N,) bool
    iterations: np.ndarray  # (N,) int
    residual: np.ndarray   # (N,) max |s(q) − s| in m
    kci: np.ndarray | None = None       # (N,) KCI (1) of the final pose
    singular: np.ndarray | None = None  # (N,) bool, kci < singular_kci: the strokes do not fix the pose there
    singular_kci: float = SINGULAR_KCI  # (1) the threshold used


#: Default initial pose for forward kinematics: the middle of the stroke range, untilted.
def default_initial_pose(model: Model) -> np.ndarray:
    s_mid = 0.5 * (model.s_min + model.s_max)
    # At φ = 0, B_i = h·k + b_i·r_i with b_i·(r_i·e_i) = a: |B_i − A_i|² = h² + |b_i r_i − a e_i|².
    r_mp = model.r_mp
    re = np.einsum("ij,ij->i", r_mp, model.e)
    with np.errstate(divide="ignore"):
        horiz = np.where(re[:, None] > 1e-12, (model.a / re)[:, None] * r_mp - model.A, np.inf)
    h2 = s_mid ** 2 - np.max(np.sum(horiz ** 2, axis=1))
    h = np.sqrt(h2) if np.isfinite(h2) and h2 > 0 else s_mid
    return np.array([h, 0.0, 0.0, 0.0])


def _damped_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched A⁻¹·b; a matrix LAPACK still finds singular gets a zero step (and so stays unconverged)."""
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        out = np.zeros(b.shape)
        for i in range(A.shape[0]):
            try:
                out[i] = np.linalg.solve(A[i], b[i])
            except np.linalg.LinAlgError:
                pass
        return np.where(np.isfinite(out), out, 0.0)


def forward_kinematics(model: Model, s, q0=None, tol: float = 1e-12, max_iter: int = 50,
                       damping: float = 1e-9, singular_kci: float = SINGULAR_KCI) -> ForwardKinematicsResult:
    """Poses that produce the strokes ``s`` (N, 4), by a damped Newton method on s(q) − s = 0.

    Starts from ``q0`` (N, 4) or (4,) or :func:`default_initial_pose`; steps are Levenberg-Marquardt damped
    (by ``max(damping, FK_RELATIVE_DAMPING·‖JᵀJ‖_F)``) and halved while the residual does not decrease.
    Reports per pose whether it converged (residual ≤ tol in metres); a stroke set no pose reaches ends with
    ``converged = False``, never an exception. A final pose whose KCI is below ``singular_kci`` is flagged
    ``singular``: there the strokes do not determine the pose (e.g. alpha = pi/4, untilted: heave and yaw
    change all four strokes alike), so a converged answer is one of many.
    """
    s = np.asarray(s, dtype=float)
    if s.ndim == 1:
        s = s[None, :]
    if s.ndim != 2 or s.shape[1] != 4:
        raise ValueError(f"s: strokes must have shape (N, 4), got {s.shape}")
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise ValueError("s: strokes must be finite and > 0 m")
    N = s.shape[0]
    q = np.broadcast_to(default_initial_pose(model) if q0 is None else np.asarray(q0, dtype=float), (N, 4)).copy()
    as_poses(q, "q0")
    iters = np.zeros(N, dtype=int)
    active = np.ones(N, dtype=bool)

    def residual(qq):
        with np.errstate(invalid="ignore", divide="ignore"):
            kin = inverse_kinematics(model, qq)
        res = kin.strokes - s[idx]
        return np.where(np.isfinite(res), res, 1e3)

    res_norm = np.full(N, np.inf)
    for it in range(max_iter):
        idx = np.nonzero(active)[0]
        if idx.size == 0:
            break
        qa = q[idx]
        r = residual(qa)
        rn = np.abs(r).max(axis=1)
        res_norm[idx] = rn
        done = rn <= tol
        active[idx[done]] = False
        idx, qa, r, rn = idx[~done], qa[~done], r[~done], rn[~done]
        if idx.size == 0:
            break
        J, _ = stroke_jacobian(model, qa)
        J = np.where(np.isfinite(J), J, 0.0)
        JT = np.swapaxes(J, 1, 2)
        JTJ = JT @ J
        mu = np.maximum(damping, FK_RELATIVE_DAMPING * np.linalg.norm(JTJ, axis=(1, 2)))
        A = JTJ + mu[:, None, None] * np.eye(4)
        step = -_damped_solve(A, JT @ r[..., None])[..., 0]
        lam = np.ones(idx.size)
        for _ in range(20):
            trial = qa + lam[:, None] * step
            trial[:, 0] = np.maximum(trial[:, 0], 1e-3)
            trial[:, 2] = np.clip(trial[:, 2], -PHI_Y_LIMIT * 0.999, PHI_Y_LIMIT * 0.999)
            rt = np.abs(residual(trial)).max(axis=1)
            better = rt < rn
            if better.all():
                break
            lam = np.where(better, lam, 0.5 * lam)
        q[idx] = trial
        iters[idx] += 1
    idx = np.arange(N)
    final = np.abs(residual(q)).max(axis=1)
    k = jacobians(model, q).kci
    return ForwardKinematicsResult(q=q, converged=final <= max(tol, 1e-10), iterations=iters, residual=final,
                                   kci=k, singular=k < singular_kci, singular_kci=float(singular_kci))
