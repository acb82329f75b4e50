"""The geometry of the 4RPSP+PS: the one place where body positions are written (eqs. 1-5, 36-37, 51, 56).

Every function takes jets (:mod:`rpsp._jet`) so the same lines give positions, velocities, accelerations
and Jacobians. Shapes: N poses, legs on axis -2, xyz on axis -1.

Conventions (docs/model.md, "Frames and geometry"): A_i = a·e_i; C = h·k; R = Rz(φz)·Ry(φy)·Rx(φx);
r_i = R·r_mp,i; the slider offset b_i = a / (r_i·e_i) puts B_i = C + b_i·r_i in the R joint's plane
((B_i − A_i)·e_i = 0); s_i = |B_i − A_i|, f_i = (B_i − A_i)/s_i.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jet import Jet, stack
from .model import Model

K_AXIS = np.array([0.0, 0.0, 1.0])


def hat(w: np.ndarray) -> np.ndarray:
    """Skew matrix [w]× of vectors on the last axis: (..., 3) → (..., 3, 3)."""
    z = np.zeros_like(w[..., 0])
    return np.stack([np.stack([z, -w[..., 2], w[..., 1]], -1),
                     np.stack([w[..., 2], z, -w[..., 0]], -1),
                     np.stack([-w[..., 1], w[..., 0], z], -1)], -2)


def vee(S: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat` (antisymmetric part): (..., 3, 3) → (..., 3)."""
    return 0.5 * np.stack([S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]], -1)


def rotation_matrix(phi: np.ndarray) -> np.ndarray:
    """R = Rz(φz)·Ry(φy)·Rx(φx) (eq. 4) for φ of shape (..., 3)."""
    return rotation_jet(Jet(np.asarray(phi, dtype=float), order=0)).c0


def rotation_jet(phi: Jet) -> Jet:
    """Jet of R(φ) (eq. 4) from a jet of the Euler angles φ (..., 3)."""
    sx, cx = phi[0].sin_cos()
    sy, cy = phi[1].sin_cos()
    sz, cz = phi[2].sin_cos()
    row0 = stack([cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx])
    row1 = stack([sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx])
    row2 = stack([-sy, cy * sx, cy * cx])
    return stack([row0, row1, row2], axis=-2)


def euler_rate_matrix(phi: np.ndarray) -> np.ndarray:
    """E(φ) with ω = E(φ)·φ̇ (base-frame angular velocity), shape (..., 3, 3).

    Columns: Rz·Ry·i (for φ̇x), Rz·j (for φ̇y), k (for φ̇z). Singular at cos φy = 0.
    """
    phi = np.asarray(phi, dtype=float)
    cy, sy = np.cos(phi[..., 1]), np.sin(phi[..., 1])
    cz, sz = np.cos(phi[..., 2]), np.sin(phi[..., 2])
    z, o = np.zeros_like(cy), np.ones_like(cy)
    col_x = np.stack([cz * cy, sz * cy, -sy], -1)
    col_y = np.stack([-sz, cz, z], -1)
    col_z = np.stack([z, z, o], -1)
    return np.stack([col_x, col_y, col_z], -1)


@dataclass
class Geometry:
    """Jets of every point and direction of the mechanism at N poses."""

    h: Jet       # (N,)
    R: Jet       # (N, 3, 3)
    r: Jet       # (N, 4, 3) passive P-joint axes r_i
    re: Jet      # (N, 4) r_i · e_i
    b: Jet       # (N, 4) slider offsets
    C: Jet       # (N, 3)
    B: Jet       # (N, 4, 3)
    s: Jet       # (N, 4) strokes
    f: Jet       # (N, 4, 3) leg directions


def geometry(model: Model, h: Jet, R: Jet) -> Geometry:
    """Push jets of the heave h (N,) and the platform rotation R (N,3,3) through eqs. 1-5.

    The legs come in two opposite pairs (r_3 = −r_1, e_3 = −e_1; r_4 = −r_2, e_4 = −e_2), so everything is
    written with the two distinct axes u = r_1, v = r_2 on scalar (N,) jets and stacked at the end:
    b_1 = b_3 = a/u_x, b_2 = b_4 = a/v_y, and with (B_i − A_i)·e_i = 0
    B_1 − A_1 = (0, b_1 u_y, h + b_1 u_z), B_3 − A_3 = (0, −b_1 u_y, h − b_1 u_z),
    B_2 − A_2 = (b_2 v_x, 0, h + b_2 v_z), B_4 − A_4 = (−b_2 v_x, 0, h − b_2 v_z).
    """
    ca, sa = np.cos(model.alpha), np.sin(model.alpha)
    X, Y = R[:, 0], R[:, 1]  # first two columns of R
    u = X * ca - Y * sa      # r_1 = R·[cos α, −sin α, 0]
    v = X * ca + Y * sa      # r_2 = R·[cos α, sin α, 0]
    ux, uy, uz = u[0], u[1], u[2]
    vx, vy, vz = v[0], v[1], v[2]
    b1 = model.a / ux
    b2 = model.a / vy
    p1y, p1z = b1 * uy, b1 * uz
    p2x, p2z = b2 * vx, b2 * vz
    z1p, z1m = h + p1z, h - p1z
    z2p, z2m = h + p2z, h - p2z
    s1 = (p1y * p1y + z1p * z1p).sqrt()
    s3 = (p1y * p1y + z1m * z1m).sqrt()
    s2 = (p2x * p2x + z2p * z2p).sqrt()
    s4 = (p2x * p2x + z2m * z2m).sqrt()
    zero = Jet(np.zeros_like(h.c0))
    d1 = stack([zero, p1y, z1p])
    d2 = stack([p2x, zero, z2p])
    d3 = stack([zero, -p1y, z1m])
    d4 = stack([-p2x, zero, z2m])
    d = stack([d1, d2, d3, d4], axis=-2)
    s = stack([s1, s2, s3, s4])
    f = d / s.lin(lambda x: x[..., None])
    r = stack([u, v, -u, -v], axis=-2)
    re = stack([ux, vy, ux, vy])
    b = stack([b1, b2, b1, b2])
    C = stack([zero, zero, h])
    B = d + model.A
    return Geometry(h=h, R=R, r=r, re=re, b=b, C=C, B=B, s=s, f=f)


def leg_frames(model: Model, f: np.ndarray) -> np.ndarray:
    """R_leg,i = [e_i, f_i × e_i, f_i] (eq. 36), shape (N, 4, 3, 3)."""
    e = np.broadcast_to(model.e, f.shape)
    return np.stack([e, np.cross(f, e), f], -1)


def block_frames(r: np.ndarray, k_mp: np.ndarray) -> np.ndarray:
    """R_bl,i = [r_i, k_mp × r_i, k_mp] (eq. 37), shape (N, 4, 3, 3)."""
    k = np.broadcast_to(k_mp[..., None, :], r.shape)
    return np.stack([r, np.cross(k, r), k], -1)


def pose_jets_euler(q: np.ndarray, qd: np.ndarray | None = None, qdd: np.ndarray | None = None,
                    order: int = 2) -> tuple[Jet, Jet]:
    """Jets of (h, R) along q(t) = q + qd·t + ½·qdd·t² (Euler coordinates). qd/qdd may have a leading K axis."""
    q = np.asarray(q, dtype=float)
    c1 = None if qd is None else np.asarray(qd, dtype=float)
    c2 = None if qdd is None else 0.5 * np.asarray(qdd, dtype=float)
    if c1 is None:
        order = 0
    qj = Jet(q, c1, c2, order)
    return qj[0], rotation_jet(qj.lin(lambda x: x[..., 1:4]))


def pose_jets_twist(q: np.ndarray, nu: np.ndarray, order: int = 2) -> tuple[Jet, Jet]:
    """Jets of (h, R) along the constant-twist motion h(t) = h + ḣ·t, R(t) = exp([ω]·t)·R.

    ``nu`` = [ḣ, ω] (base-frame ω), shape (..., N, 4) with an optional leading direction axis K.
    """
    q = np.asarray(q, dtype=float)
    nu = np.asarray(nu, dtype=float)
    R0 = rotation_matrix(q[..., 1:4])
    W = hat(nu[..., 1:4])
    R1 = W @ R0
    R2 = 0.5 * (W @ R1) if order >= 2 else None
    return Jet(q[..., 0], nu[..., 0], None, order), Jet(R0, R1, R2, order)


def angular_velocity_acceleration(R: Jet) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Base-frame ω and ω̇ of a rotation jet: [ω] = Ṙ·Rᵀ, [ω̇] = (R̈ − [ω]·Ṙ)·Rᵀ."""
    if R.c1 is None:
        return None, None
    Rt = np.swapaxes(R.c0, -1, -2)
    w = vee(R.c1 @ Rt)
    if R.order < 2:
        return w, None
    R2 = 2.0 * R.c2 if R.c2 is not None else 0.0
    wd = vee((R2 - hat(w) @ R.c1) @ Rt)
    return w, wd


def leg_angular(f: Jet) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Leg angular velocity and acceleration: ω_i = f_i × ḟ_i, ω̇_i = f_i × f̈_i (the leg turns about e_i ⟂ f_i)."""
    if f.c1 is None:
        return None, None
    w = np.cross(f.c0, f.c1)
    if f.order < 2:
        return w, None
    wd = np.cross(f.c0, 2.0 * f.c2) if f.c2 is not None else np.zeros_like(w)
    return w, wd


__all__ = ["Geometry", "geometry", "rotation_matrix", "rotation_jet", "euler_rate_matrix", "hat", "vee",
           "leg_frames", "block_frames", "pose_jets_euler", "pose_jets_twist", "angular_velocity_acceleration",
           "leg_angular"]
