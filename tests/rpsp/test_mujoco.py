"""Cross-validation of the core's dynamics (Kane, virtual work) with the MuJoCo physics engine.

The MJCF export (:mod:`rpsp.mjcf`) is a kinematic tree plus ``connect`` equalities. MuJoCo's actuator forces
come from ``mj_inverse`` on the tree (its own recursive Newton-Euler) and the loop-closure Jacobian; only the
core's position-level inverse kinematics feeds it (velocities and accelerations are finite differences).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from rpsp import dynamics, mjcf  # noqa: E402
from rpsp.kinematics import euler_rates_to_twist, inverse_kinematics  # noqa: E402
from rpsp.model import make_model  # noqa: E402
from rpsp.trajectory import PAPER_T_END, paper_trajectory  # noqa: E402

FORCE_RTOL = 1e-4


def _rel_force_error(F_mj, F_core):
    """Per sample: max_i |F_mj − F_core| / max_i |F_core|."""
    return np.abs(F_mj - F_core).max(axis=1) / np.abs(F_core).max(axis=1)


def _random_inertia(rng, scale):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return (Q * (scale * np.array([0.8, 1.0, 1.3]))) @ Q.T


@pytest.fixture(scope="module")
def design1():
    return make_model(0.83, 0.46)


@pytest.fixture(scope="module")
def general_model(design1):
    """Full (non-diagonal) inertias and an off-axis cabin: exposes any frame or axis-order mistake."""
    rng = np.random.default_rng(7)
    return design1.with_params(I_mp=_random_inertia(rng, 1.8), I_sc=_random_inertia(rng, 9.0),
                               I_cyl=_random_inertia(rng, 0.6), I_pis=_random_inertia(rng, 0.5),
                               I_bl=_random_inertia(rng, 0.3), d_sc=[0.1, -0.05, 1.1], l_cyl=0.6, l_pis=0.45)


def _compile(model, q0):
    mjm = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(model, q0))
    return mjm, mujoco.MjData(mjm)


@pytest.mark.parametrize("q0", [None, [1.9, 0.05, -0.03, 0.1], [0.96, 0.47, 0.5, 0.4]])
def test_export_closes_and_matches_bodies(general_model, q0):
    model = general_model
    mjm, d = _compile(model, q0)
    assert (mjm.nq, mjm.nv, mjm.neq, mjm.nu) == (17, 16, 4, 4)
    assert mjm.body_mass.sum() == pytest.approx(model.total_mass, rel=1e-14)
    mujoco.mj_forward(mjm, d)
    # loop closure at the reference configuration
    assert d.nefc == 12
    assert np.abs(d.efc_pos).max() <= 1e-8
    for i in range(4):
        gap = d.xpos[mjm.body(f"pis{i + 1}").id] - d.xpos[mjm.body(f"block{i + 1}").id]
        assert np.abs(gap).max() <= 1e-8
    # every mass centre and every inertia (about the mass centre, base frame) as docs/model.md ("Bodies") defines them,
    # written out here from the core's public inverse kinematics
    kin = inverse_kinematics(model, mjcf.reference(model, q0).q0)
    R, C, B, f, r = kin.R[0], kin.C[0], kin.B[0], kin.f[0], kin.r[0]
    k_mp = R[:, 2]
    want = {"platform": (C, R @ model.I_mp @ R.T), "cabin": (C + R @ model.d_sc, R @ model.I_sc @ R.T),
            "ps": (C - 0.5 * model.l_pl * np.array([0.0, 0.0, 1.0]), None)}
    for i in range(4):
        e = model.e[i]
        Rl = np.stack([e, np.cross(f[i], e), f[i]], -1)
        Rb = np.stack([r[i], np.cross(k_mp, r[i]), k_mp], -1)
        want[f"cyl{i + 1}"] = (model.A[i] + model.l_cyl * f[i], Rl @ model.I_cyl @ Rl.T)
        want[f"pis{i + 1}"] = (B[i] - model.l_pis * f[i], Rl @ model.I_pis @ Rl.T)
        want[f"block{i + 1}"] = (B[i], Rb @ model.I_bl @ Rb.T)
    for name, (p_core, I_core) in want.items():
        bid = mjm.body(name).id
        Rm = d.ximat[bid].reshape(3, 3)
        np.testing.assert_allclose(d.xipos[bid], p_core, atol=1e-12, err_msg=name)
        if I_core is not None:
            np.testing.assert_allclose(Rm @ np.diag(mjm.body_inertia[bid]) @ Rm.T, I_core, atol=1e-10,
                                       err_msg=name)


def test_rejects_undefined_reference(design1):
    with pytest.raises(ValueError, match="q0"):
        mjcf.to_mjcf(design1, [1.9, 0.0, 0.0, 3.0])


@pytest.mark.parametrize("which", ["appendix_a", "general"])
def test_inverse_dynamics_paper_trajectory(design1, general_model, which):
    """Eq. 98 for design (0.83, 0.46), whole 2π s (KCI 0.26-0.37, no singular instant)."""
    model = design1 if which == "appendix_a" else general_model
    traj = paper_trajectory()
    t = np.linspace(0.0, PAPER_T_END, 241)
    t0 = time.perf_counter()
    res = mjcf.inverse_dynamics_mujoco(model, traj, t)
    wall = time.perf_counter() - t0
    core = dynamics.inverse_dynamics(model, traj, t=t)
    assert not core.near_singular.any()
    # the prescribed tree motion satisfies the closed chain at position, velocity and acceleration level
    assert res.gap_pos.max() <= 1e-8
    assert res.gap_vel.max() <= 1e-8
    assert res.gap_acc.max() <= 1e-6
    assert res.cond.max() < 1e3
    err = _rel_force_error(res.forces, core.forces)
    print(f"\n[{which}] max rel force error {err.max():.2e} (max |F| {np.abs(core.forces).max():.1f} N), "
          f"{t.size} samples in {wall * 1e3:.0f} ms")
    assert err.max() <= FORCE_RTOL
    # energies: T equal, U equal up to a constant (both are zero at z = 0 here, so the offset is ~0 too)
    T_core, U_core = dynamics.energies(model, core.q, core.qd)
    assert np.abs(res.T - T_core).max() <= 1e-8 * max(1.0, T_core.max())
    dU = res.U - U_core
    assert np.ptp(dU) <= 1e-8 * np.abs(U_core).max()
    print(f"[{which}] |T_mj − T| ≤ {np.abs(res.T - T_core).max():.1e} J, U offset spread {np.ptp(dU):.1e} J")


def test_power_balance_with_mujoco_energy(design1):
    """Σ F_i·ṡ_i (MuJoCo's forces) = d(T+U)/dt (MuJoCo's energy functions), central differences in time."""
    traj = paper_trajectory()
    t = np.linspace(0.2, PAPER_T_END - 0.2, 41)
    dt = 1e-4
    res = mjcf.inverse_dynamics_mujoco(design1, traj, t)
    ep = mjcf.inverse_dynamics_mujoco(design1, traj, t + dt)
    em = mjcf.inverse_dynamics_mujoco(design1, traj, t - dt)
    dEdt = ((ep.T + ep.U) - (em.T + em.U)) / (2 * dt)
    sd = dynamics.inverse_dynamics(design1, traj, t=t).stroke_rates
    P = np.einsum("ni,ni->n", res.forces, sd)
    assert np.abs(P - dEdt).max() <= 1e-5 * np.abs(P).max()


def test_design2_through_its_singularity():
    """(0.96, 0.69) crosses a type-II singularity at t ≈ 0.5594 s: forces reach kilonewtons; they agree
    wherever the problem is not singular (KCI ≥ 0.01), and MuJoCo's system becomes ill-conditioned there too."""
    model = make_model(0.96, 0.69)
    traj = paper_trajectory()
    t = np.linspace(0.3, 0.9, 121)
    res = mjcf.inverse_dynamics_mujoco(model, traj, t)
    core = dynamics.inverse_dynamics(model, traj, t=t)
    assert len(core.singular_times) == 1 and abs(core.singular_times[0] - 0.5594) < 1e-3
    ok = core.kci >= 0.01
    assert ok.sum() > 80 and np.abs(core.forces[ok]).max() > 1000.0
    err = _rel_force_error(res.forces[ok], core.forces[ok])
    assert err.max() <= FORCE_RTOL
    k_s = int(np.argmin(np.abs(t - core.singular_times[0])))
    assert res.cond[k_s] > 100 * np.median(res.cond)


@pytest.mark.parametrize("change, factor", [(dict(I_cyl=[1.0, 0.89, 0.24]), 10), (dict(l_pis=0.52), 10),
                                            (dict(d_sc=[0.0, 0.05, 1.1]), 10), (dict(m_bl=0.3), 10),
                                            (dict(I_bl=[0.27, 0.23, 0.33]), 1)])
def test_comparison_detects_a_wrong_export(design1, change, factor):
    """Negative control: an export with one parameter changed disagrees beyond the tolerance (the light
    blocks' inertia moves the forces least: ~1.6e-4 for swapped x/z moments)."""
    traj = paper_trajectory()
    t = np.linspace(0.0, PAPER_T_END, 61)
    core = dynamics.inverse_dynamics(design1, traj, t=t)
    wrong = mjcf.to_mjcf(design1.with_params(**change), traj(t[:1])[0][0])
    res = mjcf.inverse_dynamics_mujoco(design1, traj, t, xml=wrong)
    assert _rel_force_error(res.forces, core.forces).max() > factor * FORCE_RTOL


def _simulate(model, traj, dt, t_end):
    """mj_step from the trajectory's state at t = 0 with the core's forces as controls; (final qpos error
    against the trajectory, max loop-closure gap)."""
    q0 = traj(np.array([0.0]))[0][0]
    mjm = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(model, q0, timestep=dt))
    d = mujoco.MjData(mjm)
    ref = mjcf.reference(model, q0)
    # initial state: tree coordinates and their rates (5-point differences) at t = 0
    h = 1e-4
    qp = mjcf.tree_qpos(mjm, mjcf.tree_coordinates(model, traj(np.arange(-2, 3) * h)[0], ref))
    qvel = (qp[0] - 8 * qp[1] + 8 * qp[3] - qp[4]) / (12 * h)  # valid for the scalar joints
    v = np.zeros(mjm.nv)
    for name in mjcf.JOINT_NAMES:
        if name != "platform":
            v[mjcf.dof_index(mjm, name)] = qvel[mjm.jnt_qposadr[mjm.joint(name).id]]
    q, qd, _ = traj(np.array([0.0]))
    a = mjcf.dof_index(mjm, "platform")
    v[a:a + 3] = ref.R0.T @ euler_rates_to_twist(q, qd)[0, 1:]  # body-frame angular velocity
    d.qpos[:] = qp[2]
    d.qvel[:] = v
    n = int(round(t_end / dt))
    F = dynamics.inverse_dynamics(model, traj, t=(np.arange(n) + 0.5) * dt).forces  # mid-step hold
    gap = 0.0
    for k in range(n):
        d.ctrl[:] = F[k]
        mujoco.mj_step(mjm, d)
        gap = max(gap, float(np.abs(d.efc_pos).max()))
    assert d.time == pytest.approx(t_end)
    want = mjcf.tree_qpos(mjm, mjcf.tree_coordinates(model, traj(np.array([d.time]))[0], ref))[0]
    return float(np.abs(d.qpos - want).max()), gap


def test_forward_simulation_tracks_the_trajectory(design1):
    """MuJoCo's forward dynamics driven by the core's inverse-dynamics forces retraces eq. 98 for 0.5 s
    (the machine is open-loop unstable beyond a second or two), converging to it at first order in the
    time step, with the loop held closed by the equality constraints (gap ~ dt²)."""
    traj = paper_trajectory()
    e1, g1 = _simulate(design1, traj, 5e-4, 0.5)
    e2, g2 = _simulate(design1, traj, 2.5e-4, 0.5)
    print(f"\nforward 0.5 s: qpos error {e1:.2e} (dt 5e-4), {e2:.2e} (dt 2.5e-4); gaps {g1:.1e}, {g2:.1e} m")
    assert e1 <= 5e-4 and g1 <= 1e-6 and g2 <= 1e-7
    assert 1.8 <= e1 / e2 <= 2.2
