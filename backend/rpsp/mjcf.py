"""Export a 4RPSP+PS design to MuJoCo (MJCF) as a closed chain, for an independent check of the dynamics.

The machine is written as a kinematic tree plus four ``connect`` equality constraints (the spherical joints
at B_i), following docs/model.md ("Bodies") and docs/mujoco.md::

    worldbody
      ps          slide z          (the passive PS leg: uniform bar, translation only)
        platform  ball at C        (platform inertia; the cabin is a welded child body "cabin")
          block_i slide r_mp,i     (in the platform frame; frame [r_mp,i, k × r_mp,i, k])
      cylinder_i  hinge e_i at A_i (frame [e_i, f_i × e_i, f_i] at the reference pose)
        piston_i  slide along f_i  (body origin at B_i, so the connect anchor is its origin)
    connect piston_i ↔ block_i at B_i

Every body frame coincides with the core's local frame for that body (eqs. 36-37), so the inertias are the
model's ``I_*`` matrices verbatim (``fullinertia``) about mass centres placed exactly as in
:mod:`rpsp.dynamics`. The cylinder and piston frames are built at the reference pose ``q0``; as the leg turns
about e_i the frame [e_i, f_i × e_i, f_i] turns with it, so the body frame stays the core's leg frame.

The reference configuration (``qpos0``: every joint at 0, ball at identity) *is* the pose ``q0``, so MuJoCo
computes the second connect anchor on a closed chain. :func:`tree_qpos` maps any other pose to the tree's
joint coordinates. Actuators are motors on the four piston slides (gear 1): the control is the core's
actuator force F_i (N, positive extends the leg), because the piston slide coordinate is s_i − s_i(q0).

The module is numpy-only; :func:`inverse_dynamics_mujoco` imports ``mujoco`` when called.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kinematics import as_poses, inverse_kinematics
from .model import Model

#: Solver settings of the export: Newton, small step, stiff equality constraints, no contacts.
TIMESTEP = 1e-4
SOLREF = "0.0002 1"
SOLIMP = "0.9999 0.9999 0.001 0.5 2"

JOINT_NAMES = (["ps", "platform"] + [f"block{i + 1}" for i in range(4)]
               + [f"cyl{i + 1}" for i in range(4)] + [f"pis{i + 1}" for i in range(4)])


def _f(x: float) -> str:
    return repr(float(x))


def _v(x) -> str:
    return " ".join(_f(c) for c in np.asarray(x, dtype=float).ravel())


def mat_to_quat(Rm: np.ndarray) -> np.ndarray:
    """Unit quaternion [w, x, y, z] (w ≥ 0) of a rotation matrix (Shepperd's method)."""
    Rm = np.asarray(Rm, dtype=float)
    tr = np.trace(Rm)
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = np.array([0.25 * s, (Rm[2, 1] - Rm[1, 2]) / s, (Rm[0, 2] - Rm[2, 0]) / s, (Rm[1, 0] - Rm[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(Rm)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + Rm[i, i] - Rm[j, j] - Rm[k, k], 0.0))
        q = np.empty(4)
        q[0] = (Rm[k, j] - Rm[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (Rm[j, i] + Rm[i, j]) / s
        q[1 + k] = (Rm[k, i] + Rm[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def _fullinertia(I: np.ndarray) -> str:
    I = np.asarray(I, dtype=float)
    return _v([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])


def reference_pose(model: Model) -> np.ndarray:
    """An untilted pose at the middle of the stroke range (the default ``q0`` of :func:`to_mjcf`)."""
    s_mid = 0.5 * (model.s_min + model.s_max)
    r_mp, e = model.r_mp, model.e
    re = np.einsum("ij,ij->i", r_mp, e)
    if np.any(re <= 1e-12):
        raise ValueError("q0: the untilted pose leaves a slider undefined (r_i·e_i <= 0); pass q0")
    horiz = (model.a / re)[:, None] * r_mp - model.A
    h2 = s_mid ** 2 - float(np.max(np.sum(horiz ** 2, axis=1)))
    return np.array([math.sqrt(h2) if h2 > 0 else s_mid, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class Reference:
    """The reference pose of an export and the tree quantities at it."""

    q0: np.ndarray      # (4,) pose
    R0: np.ndarray      # (3, 3) platform rotation
    b0: np.ndarray      # (4,) slider offsets
    s0: np.ndarray      # (4,) strokes
    leg0: np.ndarray    # (4, 3, 3) leg frames [e_i, f_i × e_i, f_i]


def reference(model: Model, q0=None) -> Reference:
    """Tree quantities at the reference pose ``q0`` (default :func:`reference_pose`); checks it is defined."""
    q0 = reference_pose(model) if q0 is None else as_poses(q0, "q0")[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        kin = inverse_kinematics(model, q0)
    if not kin.defined[0] or not np.all(kin.slider_offsets[0] > 0):
        raise ValueError(f"q0: pose {q0.tolist()} leaves a slider undefined (r_i·e_i <= 0)")
    f = kin.f[0]
    e = model.e
    leg0 = np.stack([e, np.cross(f, e), f], -1)
    return Reference(q0=q0, R0=kin.R[0], b0=kin.slider_offsets[0], s0=kin.strokes[0], leg0=leg0)


def to_mjcf(model: Model, q0=None, timestep: float = TIMESTEP, name: str | None = None) -> str:
    """MJCF text of ``model`` as a closed chain whose reference configuration is the pose ``q0``.

    ``q0 = [h, φx, φy, φz]`` must leave every slider defined (default: untilted, mid-stroke). Masses and
    inertias are the model's; gravity is −g·k; no contacts, damping, armature or friction loss.
    """
    ref = reference(model, q0)
    h0 = float(ref.q0[0])
    r_mp, A = model.r_mp, model.A
    k = np.array([0.0, 0.0, 1.0])
    title = name or f"rpsp_a{model.a:.6g}_alpha{model.alpha:.6g}"
    L = []
    w = L.append
    w(f'<mujoco model="{title}">')
    w('  <compiler angle="radian" inertiafromgeom="false" autolimits="true" boundmass="0" boundinertia="0"/>')
    w(f'  <option timestep="{_f(timestep)}" gravity="0 0 {_f(-model.g)}" integrator="implicitfast" '
      'solver="Newton" iterations="200" ls_iterations="50" tolerance="1e-14" noslip_iterations="20" '
      'noslip_tolerance="1e-14">')
    w('    <flag contact="disable" energy="enable"/>')
    w('  </option>')
    w('  <default>')
    w('    <joint damping="0" armature="0" frictionloss="0" stiffness="0" limited="false"/>')
    w('    <geom contype="0" conaffinity="0" group="1"/>')
    w(f'    <equality solref="{SOLREF}" solimp="{SOLIMP}"/>')
    w('  </default>')
    w('  <worldbody>')
    w('    <light pos="0 0 6" dir="0 0 -1"/>')
    w('    <geom name="floor" type="plane" size="3 3 0.05" rgba="0.8 0.8 0.8 1" group="0"/>')
    # PS leg: a bar of length l_pl below C, translating along z. Its rotational inertia never enters (the
    # body cannot rotate); MuJoCo needs a positive one, so take the slender bar's with a 2 cm radius.
    m_pl, l_pl = model.m_pl, model.l_pl
    I_bar = m_pl * l_pl ** 2 / 12.0
    w(f'    <body name="ps" pos="0 0 {_f(h0)}">')
    w('      <joint name="ps" type="slide" axis="0 0 1"/>')
    w(f'      <inertial pos="0 0 {_f(-0.5 * l_pl)}" mass="{_f(m_pl)}" '
      f'diaginertia="{_v([I_bar, I_bar, 0.5 * m_pl * 0.02 ** 2])}"/>')
    w(f'      <geom type="capsule" fromto="0 0 0 0 0 {_f(-l_pl)}" size="0.03" rgba="0.5 0.5 0.5 1"/>')
    w(f'      <body name="platform" quat="{_v(mat_to_quat(ref.R0))}">')
    w('        <joint name="platform" type="ball"/>')
    w(f'        <inertial pos="0 0 0" mass="{_f(model.m_mp)}" fullinertia="{_fullinertia(model.I_mp)}"/>')
    w(f'        <geom type="cylinder" size="{_f(1.1 * model.a)} 0.02" rgba="0.3 0.5 0.8 0.6"/>')
    w(f'        <body name="cabin" pos="{_v(model.d_sc)}">')
    w(f'          <inertial pos="0 0 0" mass="{_f(model.m_sc)}" fullinertia="{_fullinertia(model.I_sc)}"/>')
    w('          <geom type="box" size="0.4 0.4 0.4" rgba="0.9 0.6 0.2 0.4"/>')
    w('        </body>')
    for i in range(4):
        Rb = np.stack([r_mp[i], np.cross(k, r_mp[i]), k], -1)  # block frame in the platform frame
        w(f'        <body name="block{i + 1}" pos="{_v(ref.b0[i] * r_mp[i])}" quat="{_v(mat_to_quat(Rb))}">')
        w(f'          <joint name="block{i + 1}" type="slide" axis="1 0 0"/>')
        w(f'          <inertial pos="0 0 0" mass="{_f(model.m_bl)}" fullinertia="{_fullinertia(model.I_bl)}"/>')
        w('          <geom type="box" size="0.06 0.04 0.03" rgba="0.2 0.7 0.3 1"/>')
        w('        </body>')
    w('      </body>')
    w('    </body>')
    for i in range(4):
        w(f'    <body name="cyl{i + 1}" pos="{_v(A[i])}" quat="{_v(mat_to_quat(ref.leg0[i]))}">')
        w(f'      <joint name="cyl{i + 1}" type="hinge" axis="1 0 0"/>')
        w(f'      <inertial pos="0 0 {_f(model.l_cyl)}" mass="{_f(model.m_cyl)}" '
          f'fullinertia="{_fullinertia(model.I_cyl)}"/>')
        w(f'      <geom type="capsule" fromto="0 0 0 0 0 {_f(0.9 * model.s_min)}" size="0.05" '
          'rgba="0.7 0.2 0.2 1"/>')
        w(f'      <body name="pis{i + 1}" pos="0 0 {_f(ref.s0[i])}">')
        w(f'        <joint name="pis{i + 1}" type="slide" axis="0 0 1"/>')
        w(f'        <inertial pos="0 0 {_f(-model.l_pis)}" mass="{_f(model.m_pis)}" '
          f'fullinertia="{_fullinertia(model.I_pis)}"/>')
        w(f'        <geom type="capsule" fromto="0 0 0 0 0 {_f(-0.9 * model.s_min)}" size="0.03" '
          'rgba="0.8 0.8 0.2 1"/>')
        w(f'        <site name="B{i + 1}" pos="0 0 0" size="0.02"/>')
        w('      </body>')
        w('    </body>')
    w('  </worldbody>')
    w('  <equality>')
    for i in range(4):
        w(f'    <connect name="S{i + 1}" body1="pis{i + 1}" body2="block{i + 1}" anchor="0 0 0"/>')
    w('  </equality>')
    w('  <actuator>')
    for i in range(4):
        w(f'    <motor name="F{i + 1}" joint="pis{i + 1}" gear="1" ctrllimited="false"/>')
    w('  </actuator>')
    w('</mujoco>')
    return "\n".join(L) + "\n"


@dataclass
class TreeCoordinates:
    """Joint coordinates of the exported tree at N poses (reference pose ``q0`` ↦ all zeros / identity)."""

    ps: np.ndarray        # (N,) h − h0
    quat: np.ndarray      # (N, 4) ball joint [w, x, y, z] = quat(R0ᵀ·R)
    block: np.ndarray     # (N, 4) b_i − b_i0
    cyl: np.ndarray       # (N, 4) leg angle θ_i about e_i from the reference leg direction
    pis: np.ndarray       # (N, 4) s_i − s_i0
    R: np.ndarray         # (N, 3, 3) platform rotation (for the ball's local angular velocity)


def tree_coordinates(model: Model, q, ref: Reference) -> TreeCoordinates:
    """The tree's joint coordinates at poses ``q`` (N, 4) from the core's inverse kinematics."""
    q = as_poses(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        kin = inverse_kinematics(model, q)
    R = kin.R
    Rj = np.einsum("ji,njk->nik", ref.R0, R)
    quat = np.stack([mat_to_quat(x) for x in Rj])
    # f_i in the reference leg frame is (0, −sin θ, cos θ) for a rotation θ about the local x = e_i
    fl = np.einsum("iab,nia->nib", ref.leg0, kin.f)
    theta = np.arctan2(-fl[..., 1], fl[..., 2])
    return TreeCoordinates(ps=q[:, 0] - ref.q0[0], quat=quat, block=kin.slider_offsets - ref.b0, cyl=theta,
                           pis=kin.strokes - ref.s0, R=R)


def tree_qpos(mj_model, coords: TreeCoordinates) -> np.ndarray:
    """Assemble ``qpos`` (N, nq) of a compiled export from :class:`TreeCoordinates`."""
    import mujoco

    N = coords.ps.shape[0]
    qpos = np.zeros((N, mj_model.nq))

    def adr(name):
        return mj_model.jnt_qposadr[mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)]

    qpos[:, adr("ps")] = coords.ps
    a = adr("platform")
    qpos[:, a:a + 4] = coords.quat
    for i in range(4):
        qpos[:, adr(f"block{i + 1}")] = coords.block[:, i]
        qpos[:, adr(f"cyl{i + 1}")] = coords.cyl[:, i]
        qpos[:, adr(f"pis{i + 1}")] = coords.pis[:, i]
    return qpos


def dof_index(mj_model, name: str) -> int:
    """First dof address of the named joint of a compiled export."""
    import mujoco

    return int(mj_model.jnt_dofadr[mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)])


@dataclass
class MujocoInverseResult:
    t: np.ndarray              # (n,)
    forces: np.ndarray         # (n, 4) N, actuator forces from MuJoCo
    lam: np.ndarray            # (n, 12) N, spherical-joint reaction forces (loop-closure multipliers)
    T: np.ndarray              # (n,) J, mj_energyVel
    U: np.ndarray              # (n,) J, mj_energyPos
    gap_pos: np.ndarray        # (n,) m, max |B_piston − B_block|
    gap_vel: np.ndarray        # (n,) m/s, max |Jc·qvel|
    gap_acc: np.ndarray        # (n,) m/s², max |Jc·qacc + J̇c·qvel|
    cond: np.ndarray           # (n,) condition number of [B | Jcᵀ]


def _rot_derivs(R: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives of R(t) samples on a 5-point stencil (axis 0: the 5 offsets)."""
    d1 = (R[0] - 8 * R[1] + 8 * R[3] - R[4]) / (12 * dt)
    d2 = (-R[0] + 16 * R[1] - 30 * R[2] + 16 * R[3] - R[4]) / (12 * dt * dt)
    return d1, d2


def inverse_dynamics_mujoco(model: Model, trajectory, t, q0=None, dt: float = 1e-3,
                            xml: str | None = None) -> MujocoInverseResult:
    """Actuator forces along ``trajectory`` at times ``t`` computed by MuJoCo, independently of the core's dynamics.

    The tree's joint positions come from the core's *position-level* kinematics only; their velocities and
    accelerations are 5-point central differences in time (step ``dt``). ``mj_inverse`` on the tree (equality
    constraints disabled) gives the joint forces τ = M·q̈ + c; the closed chain then needs
    τ = B·F + Jcᵀ·λ, with B mapping the 4 actuator forces onto the piston slides and Jc the loop-closure
    Jacobian (piston point minus block point at B_i, from ``mj_jac``). The square system [B | Jcᵀ]·[F; λ] = τ
    gives F and the joint reactions λ. Energies from ``mj_energyPos``/``mj_energyVel``.
    """
    import mujoco

    t = np.atleast_1d(np.asarray(t, dtype=float))
    ref = reference(model, q0 if q0 is not None else trajectory(t[:1])[0][0])
    mjm = mujoco.MjModel.from_xml_string(xml if xml is not None else to_mjcf(model, ref.q0))
    mjd = mujoco.MjData(mjm)
    nv = mjm.nv
    n = t.size
    offs = np.array([-2, -1, 0, 1, 2]) * dt
    tt = (t[None, :] + offs[:, None]).ravel()
    c = tree_coordinates(model, trajectory(tt)[0], ref)
    qpos5 = tree_qpos(mjm, c).reshape(5, n, mjm.nq)
    R5 = c.R.reshape(5, n, 3, 3)
    qpos = qpos5[2]
    qvel = np.zeros((n, nv))
    qacc = np.zeros((n, nv))
    # scalar joints: 5-point differences of the coordinates
    for jn in JOINT_NAMES:
        if jn == "platform":
            continue
        jid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, jn)
        qa, da = mjm.jnt_qposadr[jid], mjm.jnt_dofadr[jid]
        x = qpos5[:, :, qa]
        qvel[:, da] = (x[0] - 8 * x[1] + 8 * x[3] - x[4]) / (12 * dt)
        qacc[:, da] = (-x[0] + 16 * x[1] - 30 * x[2] + 16 * x[3] - x[4]) / (12 * dt * dt)
    # ball: body-frame angular velocity and acceleration, ω_b = vee(Rᵀ Ṙ), ω̇_b = vee(Rᵀ R̈ − [ω_b]²)
    R, (R1, R2) = R5[2], _rot_derivs(R5, dt)
    Rt = np.swapaxes(R, -1, -2)
    Wb = Rt @ R1
    wb = 0.5 * np.stack([Wb[:, 2, 1] - Wb[:, 1, 2], Wb[:, 0, 2] - Wb[:, 2, 0], Wb[:, 1, 0] - Wb[:, 0, 1]], -1)
    Ab = Rt @ R2 - Wb @ Wb
    wbd = 0.5 * np.stack([Ab[:, 2, 1] - Ab[:, 1, 2], Ab[:, 0, 2] - Ab[:, 2, 0], Ab[:, 1, 0] - Ab[:, 0, 1]], -1)
    da = dof_index(mjm, "platform")
    qvel[:, da:da + 3] = wb
    qacc[:, da:da + 3] = wbd

    Bmap = np.zeros((nv, 4))
    for i in range(4):
        Bmap[dof_index(mjm, f"pis{i + 1}"), i] = 1.0
    pis_ids = [mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, f"pis{i + 1}") for i in range(4)]
    blk_ids = [mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, f"block{i + 1}") for i in range(4)]
    forces = np.zeros((n, 4))
    lam = np.zeros((n, 12))
    T = np.zeros(n)
    U = np.zeros(n)
    gp, gv, ga, cond = (np.zeros(n) for _ in range(4))
    jp, jb = np.zeros((3, nv)), np.zeros((3, nv))
    jpd, jbd = np.zeros((3, nv)), np.zeros((3, nv))
    saved = mjm.opt.disableflags
    for k in range(n):
        mjd.qpos[:] = qpos[k]
        mjd.qvel[:] = qvel[k]
        mjd.qacc[:] = qacc[k]
        mjm.opt.disableflags = saved | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        mujoco.mj_inverse(mjm, mjd)
        tau = mjd.qfrc_inverse.copy()
        mujoco.mj_energyPos(mjm, mjd)
        mujoco.mj_energyVel(mjm, mjd)
        U[k], T[k] = mjd.energy
        Jc = np.zeros((12, nv))
        Jcd = np.zeros((12, nv))
        gaps = []
        for i in range(4):
            # the connect anchor is the origin of the piston body (= B_i) and, at qpos0, of the block body
            pp, pb = mjd.xpos[pis_ids[i]].copy(), mjd.xpos[blk_ids[i]].copy()
            gaps.append(np.abs(pp - pb).max())
            mujoco.mj_jac(mjm, mjd, jp, None, pp, pis_ids[i])
            mujoco.mj_jac(mjm, mjd, jb, None, pp, blk_ids[i])
            mujoco.mj_jacDot(mjm, mjd, jpd, None, pp, pis_ids[i])
            mujoco.mj_jacDot(mjm, mjd, jbd, None, pp, blk_ids[i])
            Jc[3 * i:3 * i + 3] = jp - jb
            Jcd[3 * i:3 * i + 3] = jpd - jbd
        gp[k] = max(gaps)
        gv[k] = np.abs(Jc @ qvel[k]).max()
        ga[k] = np.abs(Jc @ qacc[k] + Jcd @ qvel[k]).max()
        Asys = np.concatenate([Bmap, Jc.T], axis=1)
        cond[k] = np.linalg.cond(Asys)
        sol = np.linalg.solve(Asys, tau)
        forces[k], lam[k] = sol[:4], sol[4:]
    mjm.opt.disableflags = saved
    return MujocoInverseResult(t=t, forces=forces, lam=lam, T=T, U=U, gap_pos=gp, gap_vel=gv, gap_acc=ga,
                               cond=cond)


__all__ = ["to_mjcf", "reference", "reference_pose", "Reference", "TreeCoordinates", "tree_coordinates",
           "tree_qpos", "dof_index", "inverse_dynamics_mujoco", "MujocoInverseResult", "mat_to_quat"]
