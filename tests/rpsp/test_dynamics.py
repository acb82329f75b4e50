"""Dynamics: body velocities vs finite differences, Lagrange vs Kane, energy balance, forward replay,
singular instants, the leg-power tensor, and the paper's trajectory."""

import math

import numpy as np
import pytest

from rpsp.dynamics import (body_states, dynamics_terms, energies, forward_dynamics, gravity_vector,
                           inverse_dynamics, inverse_dynamics_forces_fn, leg_kinetic_energy, leg_power,
                           leg_power_tensor, mass_matrix, nonlinear_effects, singular_instants)
from rpsp.geometry import pose_jets_euler, rotation_matrix
from rpsp.kinematics import euler_rates_to_twist, inverse_kinematics
from rpsp.model import make_model
from rpsp.trajectory import PAPER_Q0, PAPER_QD0, Trajectory, paper_trajectory, spline_trajectory

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def model():
    return make_model(0.83, 0.46)


def poses(n, rng=RNG):
    return np.column_stack([rng.uniform(1.6, 2.0, n), rng.uniform(-0.25, 0.25, (n, 3))])


def positions(model, q):
    h, R = pose_jets_euler(q)
    bodies, _, _ = body_states(model, h, R)
    return {b.name: b.p for b in bodies}


def test_body_velocities_match_finite_differences(model):
    q, qd = poses(30), RNG.normal(size=(30, 4))
    h, R = pose_jets_euler(q, qd[None], np.zeros((1,) + q.shape))
    bodies, _, _ = body_states(model, h, R)
    eps = 1e-6
    pp, pm = positions(model, q + eps * qd), positions(model, q - eps * qd)
    for b in bodies:
        fd = (pp[b.name] - pm[b.name]) / (2 * eps)
        assert np.abs(fd - b.v[0]).max() <= 1e-6 * max(1.0, np.abs(b.v[0]).max()), b.name


def test_body_accelerations_match_finite_differences(model):
    q, qd, qdd = poses(10), RNG.normal(size=(10, 4)), RNG.normal(size=(10, 4))
    h, R = pose_jets_euler(q, qd[None], qdd[None])
    bodies, _, _ = body_states(model, h, R)
    eps = 1e-4

    def p(t):
        return positions(model, q + qd * t + 0.5 * qdd * t * t)

    p1, p0, m1 = p(eps), p(0.0), p(-eps)
    for b in bodies:
        fd = (p1[b.name] - 2 * p0[b.name] + m1[b.name]) / eps ** 2
        assert np.abs(fd - b.a[0]).max() <= 1e-5 * max(1.0, np.abs(b.a[0]).max()), b.name


def test_angular_velocities(model):
    """Platform ω from Ṙ·Rᵀ; leg ω_i along e_i and equal to eq. 22 (which docs/model.md's errata confirm)."""
    q, qd = poses(20), RNG.normal(size=(20, 4))
    h, R = pose_jets_euler(q, qd[None], None, order=1)
    bodies, _, geo = body_states(model, h, R)
    by = {b.name: b for b in bodies}
    nu = euler_rates_to_twist(q, qd)
    assert np.allclose(by["platform"].w[0], nu[:, 1:], atol=1e-12)
    w_leg = by["cylinder"].w[0]
    # along e_i
    assert np.abs(np.cross(w_leg, model.e)).max() < 1e-12
    # eq. 22 with eq. 20: ω_i = −(1/s_i)(ḣk×f + ḃ r×f + b (ω×r)×f)
    kin = inverse_kinematics(model, q)
    f, r, b, s = kin.f, kin.r, kin.slider_offsets, kin.strokes
    w = nu[:, None, 1:]
    bd = -b * np.einsum("nij,ij->ni", np.cross(w, r), model.e) / np.einsum("nij,ij->ni", r, model.e)
    hk = np.zeros_like(f)
    hk[..., 2] = nu[:, None, 0]
    eq22 = -(np.cross(hk, f) + bd[..., None] * np.cross(r, f) + b[..., None] * np.cross(np.cross(w, r), f)) / s[..., None]
    assert np.allclose(w_leg, eq22, atol=1e-11)


def test_cabin_offset_rotates_with_platform(model):
    """Eqs. 15/17 forget the rotation: the cabin's mass centre is C + R·d_sc."""
    q = poses(5)
    p = positions(model, q)
    C = np.column_stack([np.zeros(5), np.zeros(5), q[:, 0]])
    assert np.allclose(p["cabin"], C + rotation_matrix(q[:, 1:]) @ model.d_sc)


def test_kane_equals_lagrange(model):
    """Q = d/dt(∂T/∂q̇) − ∂T/∂q + ∂U/∂q by finite differences of the energies."""
    q, qd, qdd = poses(8), RNG.normal(size=(8, 4)), RNG.normal(size=(8, 4))
    d = dynamics_terms(model, q, qd, qdd)
    eps = 1e-5
    E4 = np.eye(4)
    dTdq = np.stack([(energies(model, q + eps * E4[k], qd)[0] - energies(model, q - eps * E4[k], qd)[0]) / (2 * eps)
                     for k in range(4)], -1)
    dUdq = np.stack([(energies(model, q + eps * E4[k], qd)[1] - energies(model, q - eps * E4[k], qd)[1]) / (2 * eps)
                     for k in range(4)], -1)

    def p(t):
        qt, qdt = q + qd * t + 0.5 * qdd * t * t, qd + qdd * t
        return np.einsum("nij,nj->ni", mass_matrix(model, qt), qdt)

    Q = (p(eps) - p(-eps)) / (2 * eps) - dTdq + dUdq
    assert np.abs(Q - d.Q).max() <= 1e-6 * np.abs(d.Q).max()
    assert np.allclose(gravity_vector(model, q), dUdq, rtol=1e-7, atol=1e-6)
    assert np.allclose(nonlinear_effects(model, q, qd), d.Q - np.einsum("nij,nj->ni", d.M, qdd), atol=1e-9)


def test_mass_matrix_properties(model):
    M = mass_matrix(model, poses(50))
    assert np.abs(M - np.swapaxes(M, 1, 2)).max() < 1e-12
    assert np.linalg.eigvalsh(M).min() > 0
    # heave row: the total mass moves with ḣ... at least the platform, cabin and PS leg
    assert np.all(M[:, 0, 0] > model.m_mp + model.m_sc + model.m_pl)


def _energy_rate(model, traj, t, h=1e-3):
    """4th-order central difference of T + U along an analytic trajectory."""
    def E(tt):
        q, qd, _ = traj(tt)
        T, U = energies(model, q, qd)
        return T + U
    return (-E(t + 2 * h) + 8 * E(t + h) - 8 * E(t - h) + E(t - 2 * h)) / (12 * h)


def test_energy_balance_paper_trajectory(model):
    traj = paper_trajectory()
    t = np.linspace(0.05, 6.2, 200)
    r = inverse_dynamics(model, traj, t=t)
    assert not r.near_singular.any()
    P = np.nansum(r.powers, axis=1)
    assert np.abs(P - _energy_rate(model, traj, t)).max() < 1e-6
    assert np.abs(P - r.power_total).max() < 1e-6


def test_energy_balance_random_smooth_trajectory(model):
    w = RNG.uniform(0.5, 2.0, 4)
    ph = RNG.uniform(0, 6, 4)
    amp = np.array([0.08, 0.1, 0.1, 0.15])
    base = np.array([1.85, 0.02, -0.03, 0.05])

    def fn(t):
        t = t[:, None]
        return (base + amp * np.sin(w * t + ph), amp * w * np.cos(w * t + ph), -amp * w * w * np.sin(w * t + ph))

    traj = Trajectory(fn, 0.0, 3.0)
    t = np.linspace(0.01, 2.99, 150)
    r = inverse_dynamics(model, traj, t=t)
    assert np.abs(np.nansum(r.powers, axis=1) - _energy_rate(model, traj, t)).max() < 1e-6


def test_paper_trajectory_and_eq_103():
    traj = paper_trajectory()
    q, qd, qdd = traj(np.array([0.0]))
    assert np.allclose(q[0], PAPER_Q0) and np.allclose(qd[0], PAPER_QD0)
    t = np.linspace(0, 2 * math.pi, 50)
    eps = 1e-6
    q1, qd1, qdd1 = traj(t)
    assert np.allclose((traj(t + eps)[0] - traj(t - eps)[0]) / (2 * eps), qd1, atol=1e-8)
    assert np.allclose((traj(t + eps)[1] - traj(t - eps)[1]) / (2 * eps), qdd1, atol=1e-8)


def test_forward_dynamics_retraces_first_second(model):
    traj = paper_trajectory()
    q0, qd0, _ = traj(np.array([0.0]))
    res = forward_dynamics(model, inverse_dynamics_forces_fn(model, traj), q0[0], qd0[0], 1.0, reference=traj)
    assert res.success
    assert res.max_deviation < 1e-6


def test_singular_instants_of_the_second_designs():
    """docs/model.md: (0.96, 0.69) crosses a type-II singularity at t ≈ 0.5594 s, (0.99, 0.70) at ≈ 0.734 s."""
    traj = paper_trajectory()
    r2 = inverse_dynamics(make_model(0.96, 0.69), traj, 2001)
    assert len(r2.singular_times) == 1 and abs(r2.singular_times[0] - 0.5594) < 1e-4
    assert r2.near_singular.any()
    # forces diverge like 1/(t − t_s) and flip sign; the total power stays finite
    ts = r2.singular_times[0]
    m = make_model(0.96, 0.69)
    F = inverse_dynamics(m, traj, t=np.array([ts - 1e-3, ts - 1e-4, ts + 1e-4, ts + 1e-3])).forces
    assert np.all(np.abs(F[1]) > 5 * np.abs(F[0]) * 0.9)
    assert np.all(np.sign(F[1]) == -np.sign(F[2]))
    assert np.all(np.isfinite(r2.power_total)) and np.abs(r2.power_total).max() < 1e3
    r3 = inverse_dynamics(make_model(0.99, 0.70), traj, 2001)
    assert len(r3.singular_times) == 1 and abs(r3.singular_times[0] - 0.734) < 1e-3
    r1 = inverse_dynamics(make_model(0.83, 0.46), traj, 2001)
    assert r1.singular_times == []


def test_paper_trajectory_violates_the_paper_limits(model):
    """docs/model.md: eq. 98 leaves the paper's own limits (strokes ~0.34 m, b_i > 1.1 m, joint angles > 40°)."""
    r = inverse_dynamics(model, paper_trajectory(), 801)
    assert {"stroke_min", "slider_max", "joint_angle"} <= set(r.violations)
    assert abs(np.nanmin(r.strokes) - 0.34) < 0.01


def test_leg_power_tensor_matches_energy_derivative(model):
    """P_trans(ν) = dT_L/dt at constant twist, by finite differences along R(t) = exp([ω]t)·R0."""
    from scipy.spatial.transform import Rotation
    q, nu = poses(6), RNG.normal(size=(6, 4))
    S = leg_power_tensor(model, q)
    P = np.einsum("nijk,ni,nj,nk->n", S, nu, nu, nu)
    assert np.allclose(P, leg_power(model, q, nu), rtol=1e-10, atol=1e-10)
    assert np.abs(S - S.transpose(0, 2, 1, 3)).max() < 1e-12
    eps = 1e-5

    def TL(t):
        R = Rotation.from_rotvec(nu[:, 1:] * t).as_matrix() @ rotation_matrix(q[:, 1:])
        phi = Rotation.from_matrix(R).as_euler("ZYX")[:, ::-1]
        return leg_kinetic_energy(model, np.column_stack([q[:, 0] + nu[:, 0] * t, phi]), nu)

    assert np.allclose(P, (TL(eps) - TL(-eps)) / (2 * eps), rtol=1e-6, atol=1e-8)
    # Euler-rate convention: constant q̇
    Se = leg_power_tensor(model, q, convention="euler")
    qd = nu
    Pe = np.einsum("nijk,ni,nj,nk->n", Se, qd, qd, qd)

    def TLe(t):
        qq = q + qd * t
        return leg_kinetic_energy(model, qq, euler_rates_to_twist(qq, qd))

    assert np.allclose(Pe, (TLe(eps) - TLe(-eps)) / (2 * eps), rtol=1e-6, atol=1e-8)


def test_spline_trajectory_validation_and_accuracy(model):
    traj = paper_trajectory()
    t = np.linspace(0, 2, 200)
    q = traj(t)[0]
    sp = spline_trajectory(t, q)
    tt = np.linspace(0.2, 1.8, 30)
    assert np.abs(sp(tt)[0] - traj(tt)[0]).max() < 1e-8
    assert np.abs(sp(tt)[1] - traj(tt)[1]).max() < 1e-5
    with pytest.raises(ValueError, match="at least 4"):
        spline_trajectory(t[:3], q[:3])
    with pytest.raises(ValueError, match="increasing"):
        spline_trajectory(t[::-1], q)
    with pytest.raises(ValueError, match="finite"):
        spline_trajectory(t, np.where(t[:, None] > 1, np.nan, q))


@pytest.mark.parametrize("design", [(0.83, 0.46), (1.3, 1.2), (0.5, 0.2)])
def test_compiled_power_tensor_equals_numpy_reference(design):
    from rpsp import _fast
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    m = make_model(*design, params={"I_cyl": [[0.9, 0.1, 0.0], [0.1, 0.8, 0.05], [0.0, 0.05, 0.3]],
                                    "I_pis": [0.7, 0.75, 0.2]})
    q = poses(300)
    S_np = leg_power_tensor(m, q, backend="numpy")
    S_nb = leg_power_tensor(m, q, backend="numba")
    ok = np.isfinite(S_np).all(axis=(1, 2, 3))
    assert ok.mean() > 0.9
    assert np.abs(S_nb[ok] - S_np[ok]).max() <= 1e-10 * np.abs(S_np[ok]).max()


def test_compiled_dynamics_equal_numpy_reference():
    from rpsp import _fast
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    m = make_model(0.9, 0.6, params={"I_sc": [[10.0, 0.5, 0.1], [0.5, 7.0, 0.2], [0.1, 0.2, 8.0]],
                                     "d_sc": [0.1, -0.05, 1.1], "I_cyl": [[0.9, 0.1, 0.0], [0.1, 0.8, 0.0], [0.0, 0.0, 0.3]]})
    q, qd, qdd = poses(200), RNG.normal(size=(200, 4)), RNG.normal(size=(200, 4))
    a = dynamics_terms(m, q, qd, qdd, backend="numpy")
    b = dynamics_terms(m, q, qd, qdd, backend="numba")
    for name in ("M", "Q", "gravity", "coriolis", "J_s", "T", "U", "s", "sd"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.abs(x - y).max() <= 1e-12 * max(1.0, np.abs(x).max()), name
    # undefined slider offsets give NaN (not an exception) in both
    bad = np.array([[1.9, 0.0, 0.0, 2.0]])
    z = np.zeros((1, 4))
    assert np.isnan(dynamics_terms(m, bad, z, z, backend="numba").s).any() == np.isnan(
        dynamics_terms(m, bad, z, z, backend="numpy").s).any()


# ---- audit regressions: singular poses, non-finite forces, sample caps --------------------------------
def _run_with_timeout(fn, timeout):
    """fn() in a daemon thread: (finished, result or exception, wall s) — a hang fails the test, not the run."""
    import threading
    import time as _time
    box = {}

    def target():
        try:
            box["r"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            box["r"] = exc
    th = threading.Thread(target=target, daemon=True)
    t0 = _time.perf_counter()
    th.start()
    th.join(timeout)
    return not th.is_alive(), box.get("r"), _time.perf_counter() - t0


def _singular_start():
    """A spline trajectory of (0.5, pi/4) starting on its untilted, singular pose (J_s rank-deficient)."""
    m = make_model(0.5, math.pi / 4, params={"kci_min": 0.0})
    t = np.linspace(0.0, 1.0, 8)
    tr = spline_trajectory(t, np.column_stack([1.9 + 0.05 * t, 0.1 * t, 0.05 * t, 0.0 * t]))
    return m, tr


def test_forward_dynamics_answers_at_once_when_the_forces_are_nan_at_t0():
    m, tr = _singular_start()
    q0, qd0, _ = tr(np.array([0.0]))
    fn = inverse_dynamics_forces_fn(m, tr)
    assert np.isnan(fn(0.0)).all()
    done, r, wall = _run_with_timeout(lambda: forward_dynamics(m, fn, q0[0], qd0[0], 1.0, reference=tr), 30.0)
    assert done, "forward_dynamics hung on NaN forces at t0"
    assert not isinstance(r, BaseException), r
    assert r.success is False and "non-finite forces" in r.reason and "t = 0 s" in r.reason
    assert r.t.tolist() == [0.0] and np.array_equal(r.q[0], q0[0]) and r.max_deviation == 0.0
    assert wall < 5.0


def test_forward_dynamics_stops_on_nan_forces_mid_run(model):
    traj = paper_trajectory()
    q0, qd0, _ = traj(np.array([0.0]))
    fn = inverse_dynamics_forces_fn(model, traj)
    full = forward_dynamics(model, fn, q0[0], qd0[0], 1.0, reference=traj)
    part = forward_dynamics(model, lambda t: fn(t) if t < 0.3 else np.full(4, np.nan), q0[0], qd0[0], 1.0,
                            reference=traj)
    assert not part.success and "non-finite forces" in part.reason
    assert 0.0 < part.t[-1] < 0.3
    n = len(part.t)
    assert np.array_equal(part.q, full.q[:n])  # what was integrated before the NaN is the same replay
    assert full.success and full.reason is None and full.warning is None


def test_forward_replay_through_a_singularity_says_so():
    """(0.96, 0.69) on eq. 98 crosses det J_fwd = 0 at 0.5594 s: the replay still 'succeeds' (the forces are
    exact), but the forces fed near the crossing reach 1.39e7 N and the result must say so."""
    m = make_model(0.96, 0.69)
    traj = paper_trajectory()
    q0, qd0, _ = traj(np.array([0.0]))
    r = forward_dynamics(m, inverse_dynamics_forces_fn(m, traj), q0[0], qd0[0], 1.2, reference=traj)
    ts = inverse_dynamics(m, traj, 2001).singular_times
    assert r.success
    assert len(r.singular_times) == 1 and abs(r.singular_times[0] - ts[0]) < 1e-6
    assert r.force_peak > 1e6 and abs(r.force_peak_t - ts[0]) < 1e-3
    assert r.warning is not None and "not physically meaningful" in r.warning and "0.5594" in r.warning
    # the regular design: no crossing, no warning, a peak equal to the largest inverse-dynamics force
    m1 = make_model(0.83, 0.46)
    r1 = forward_dynamics(m1, inverse_dynamics_forces_fn(m1, traj), q0[0], qd0[0], 1.0, reference=traj)
    assert r1.singular_times == [] and r1.warning is None
    F = inverse_dynamics(m1, traj, t=np.linspace(0.0, 1.0, 2001)).forces
    assert r1.force_peak >= np.abs(F).max() * (1 - 1e-9) and r1.force_peak < 1e3


def test_trajectory_singular_throughout():
    """alpha = pi/4, untilted: det J_fwd is rounding noise (|rel| <= 4e-16) whose sign flips at random."""
    m = make_model(0.7, math.pi / 4)
    t = np.linspace(0.0, 1.0, 10)
    tr = spline_trajectory(t, np.column_stack([1.9 + 0.05 * t, 0 * t, 0 * t, 0.3 * t]))
    r = inverse_dynamics(m, tr, 1001)
    assert r.near_singular.all()
    assert math.isnan(r.force_max_abs) and "near-singular" in r.force_max_abs_reason
    assert r.singular_times == []  # no instants made of noise
    assert r.singular_intervals == [[0.0, 1.0]]
    assert singular_instants(m, tr) == []


def test_singular_instants_are_not_duplicated():
    """A root finder's evaluations clustered on one crossing, or two roots closer than SINGULAR_MERGE_S,
    give one instant."""
    from rpsp.dynamics import SINGULAR_MERGE_S, _singular_scan
    t = np.array([0.0, 0.5, 0.5 + 1e-12, 0.5 + 2e-12, 1.0])
    rel = np.array([0.4, 3e-13, -2e-16, -4e-13, -0.4])
    assert _singular_scan(t, rel, lambda a, b: 0.5 * (a + b)) == ([0.5 + 1e-12], [])
    # noise-free sign flips on both sides of one sample, 0.2·SINGULAR_MERGE_S apart
    t = np.array([0.0, 0.1, 0.1 + 0.2 * SINGULAR_MERGE_S, 0.1 + 0.4 * SINGULAR_MERGE_S])
    times, _ = _singular_scan(t, np.array([1.0, 1.0, -1e-3, 1.0]), lambda a, b: 0.5 * (a + b))
    assert times == [0.1 + 0.1 * SINGULAR_MERGE_S]


def test_explicit_times_have_the_sample_cap():
    from rpsp.trajectory import MAX_SAMPLES
    m = make_model(0.83, 0.46)
    traj = paper_trajectory()
    t = np.linspace(0.0, 1.0, MAX_SAMPLES + 1)
    import time as _time
    t0 = _time.perf_counter()
    with pytest.raises(ValueError, match=r"^t: at most 100000 samples"):
        inverse_dynamics(m, traj, t=t)
    with pytest.raises(ValueError, match=r"^t: at most"):
        singular_instants(m, traj, t=t)
    q0, qd0, _ = traj(np.array([0.0]))
    with pytest.raises(ValueError, match=r"^t_eval: at most"):
        forward_dynamics(m, inverse_dynamics_forces_fn(m, traj), q0[0], qd0[0], 1.0, t_eval=t)
    with pytest.raises(ValueError, match="n_samples"):
        traj.sample(MAX_SAMPLES + 1)
    assert _time.perf_counter() - t0 < 2.0  # refused before any evaluation
    with pytest.raises(ValueError, match=r"^t: "):
        inverse_dynamics(m, traj, t=[0.0, float("nan")])


def test_custom_trajectory_with_nan_rates_is_an_error():
    def fn(t):
        n = len(t)
        qd = np.zeros((n, 4))
        qd[t > 0.5, 2] = np.nan
        return np.tile([1.9, 0.0, 0.0, 0.0], (n, 1)), qd, np.zeros((n, 4))

    m = make_model(0.83, 0.46)
    with pytest.raises(ValueError, match=r"trajectory: qd is NaN or inf at t = 0\.6 s \(sample 6\)"):
        inverse_dynamics(m, Trajectory(fn, 0.0, 1.0), 11)
    with pytest.raises(ValueError, match="qdd must have shape"):
        inverse_dynamics(m, Trajectory(lambda t: (fn(t)[0], np.zeros((len(t), 4)), np.zeros(3)), 0.0, 1.0), 11)


# ---- the per-call data of inverse dynamics (MotionData) -----------------------------------------------
def _backends():
    from rpsp import _fast
    return ["numpy", "numba"] if _fast.HAVE_NUMBA else ["numpy"]


def _fields(x):
    import dataclasses
    return [f.name for f in dataclasses.fields(x)]


@pytest.mark.parametrize("backend", _backends())
def test_motion_data_equals_the_separate_calls(model, backend):
    """One geometry pass gives the same dynamics, forces, Jacobians, KCI, kinematics and constraints as
    dynamics_terms, jacobians, inverse_kinematics and evaluate_constraints called one by one (more poses than
    one chunk, so the chunks are joined too)."""
    from rpsp._jet import CHUNK
    from rpsp.dynamics import actuator_forces, motion_data
    from rpsp.kinematics import evaluate_constraints, jacobians
    from tests._support import assert_close

    n = CHUNK + 300
    q = np.column_stack([RNG.uniform(1.5, 2.2, n), RNG.uniform(-0.5, 0.5, (n, 2)), RNG.uniform(-1.0, 1.0, n)])
    qd, qdd = RNG.normal(size=(n, 4)), RNG.normal(size=(n, 4))
    data = motion_data(model, q, qd, qdd, backend=backend)
    terms = dynamics_terms(model, q, qd, qdd, backend=backend)
    for name in _fields(terms):
        assert_close(getattr(data.terms, name), getattr(terms, name), rtol=1e-12, what=f"terms.{name}")
    F, sing = actuator_forces(data.terms)
    F_ref, sing_ref = actuator_forces(terms)
    assert_close(F, F_ref, rtol=1e-12, what="forces")
    assert np.array_equal(sing, sing_ref)
    jac = jacobians(model, q)
    for name in _fields(jac):
        assert_close(getattr(data.jac, name), getattr(jac, name), rtol=1e-12, what=f"jac.{name}")
    assert jacobians(model, q, data=data) is data.jac
    if backend == "numpy":  # the numpy pass keeps its values: the kinematics come with it
        kin = inverse_kinematics(model, q)
        for name in _fields(kin):
            assert_close(getattr(data.kin, name), getattr(kin, name), rtol=1e-12, what=f"kin.{name}")
        assert inverse_kinematics(model, q, data=data) is data.kin
    else:
        assert data.kin is None
    cons = evaluate_constraints(model, q, data=data)
    ref = evaluate_constraints(model, q)  # compiled eqs. 96c-f and KCI when numba is there
    assert cons.feasible.any() and (~cons.feasible).any()
    assert np.array_equal(cons.violated, ref.violated)
    assert_close(cons.kci, np.where(np.isnan(ref.kci), np.nan, jac.kci), rtol=1e-12, what="kci = the Jacobians'")
    assert_close(cons.kci, ref.kci, rtol=1e-9, what="kci")  # the compiled KCI's tolerance (test_kinematics)
    assert_close(cons.tilt, ref.tilt, atol=1e-12, what="tilt")  # numpy vs compiled: test_kinematics' bounds
    assert_close(cons.joint_angle, ref.joint_angle, atol=1e-9, what="joint angle")


@pytest.mark.parametrize("backend", _backends())
def test_inverse_dynamics_pushes_the_jets_through_the_geometry_once(model, backend, monkeypatch):
    """One geometry pass per call (the dynamics', or the Jacobians' beside the compiled Kane kernel) and no
    compiled KCI: the KCI is computed once, by the Jacobians. Separately, dynamics_terms, jacobians and
    evaluate_constraints made up to four passes (the constraints ran the kinematics and the Jacobians again)."""
    from rpsp import _fast, dynamics, geometry, kinematics

    calls = {"geometry": 0, "kci_fast": 0}

    def counted(model_, h, R):
        calls["geometry"] += 1
        return geometry.geometry(model_, h, R)

    def no_kci(*args):
        calls["kci_fast"] += 1
        raise AssertionError("the KCI is computed a second time")

    monkeypatch.setattr(kinematics, "geometry", counted)
    monkeypatch.setattr(dynamics, "geometry", counted)
    monkeypatch.setattr(_fast, "kci_fast", no_kci)
    if backend == "numpy":
        monkeypatch.setattr(_fast, "HAVE_NUMBA", False)
    # a feasible path (so the constraints reach their KCI test) around (1.97 m, 0, 0, 0.77 rad)
    t = np.linspace(0.0, 2.0, 9)
    q = np.array([1.97, 0.0, 0.0, 0.77]) + np.column_stack(
        [0.02 * np.sin(t), 0.03 * np.sin(2 * t), 0.03 * np.cos(t) - 0.03, 0.05 * np.sin(t)])
    r = inverse_dynamics(model, spline_trajectory(t, q), 1001)
    assert r.singular_times == []  # no Brent refinement, which evaluates det J_fwd pose by pose
    assert calls == {"geometry": 1, "kci_fast": 0}
    assert r.violations == {} and np.all(r.kci > model.kci_min) and np.isfinite(r.forces).all()
