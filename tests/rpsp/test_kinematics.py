"""Inverse/forward kinematics, constraints, Jacobians and KCI against geometry and finite differences."""

import math

import numpy as np
import pytest

from rpsp.geometry import euler_rate_matrix, rotation_matrix
from rpsp.kinematics import (CONSTRAINT_NAMES, evaluate_constraints, euler_rates_to_twist,
                             forward_kinematics, inverse_kinematics, jacobians)
from rpsp.model import make_model

RNG = np.random.default_rng(12345)


def random_poses(n, h=(1.6, 2.1), ang=0.3, rng=RNG):
    return np.column_stack([rng.uniform(*h, n), rng.uniform(-ang, ang, (n, 3))])


@pytest.fixture(scope="module")
def model():
    return make_model(0.83, 0.46)


def test_rotation_matches_eq_4():
    phi = np.array([0.3, -0.2, 0.7])
    cx, sx, cy, sy, cz, sz = (f(x) for x in phi for f in (math.cos, math.sin))
    R4 = np.array([[cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
                   [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
                   [-sy, cy * sx, cy * cx]])
    assert np.allclose(rotation_matrix(phi), R4, atol=1e-15)


def test_geometry_identities(model):
    q = random_poses(200)
    k = inverse_kinematics(model, q)
    # B_i lies in the R joint's plane, s_i = |B_i - A_i|, f unit, B_i = C + b_i r_i (eqs. 1, 5)
    d = k.B - k.A
    assert np.abs(np.einsum("nij,ij->ni", d, model.e)).max() < 1e-14
    assert np.allclose(np.linalg.norm(d, axis=-1), k.strokes, atol=1e-14)
    assert np.allclose(np.linalg.norm(k.f, axis=-1), 1.0)
    assert np.allclose(k.B, k.C[:, None] + k.slider_offsets[..., None] * k.r, atol=1e-14)
    assert np.allclose(k.slider_offsets, model.a / np.einsum("nij,ij->ni", k.r, model.e))
    # legs 1/3 and 2/4 share slider offsets (r_3 = -r_1, e_3 = -e_1)
    assert np.allclose(k.slider_offsets[:, 0], k.slider_offsets[:, 2])


def test_vectorised_equals_single(model):
    q = random_poses(5)
    k = inverse_kinematics(model, q)
    for i in range(5):
        assert np.allclose(inverse_kinematics(model, q[i]).strokes[0], k.strokes[i], atol=0, rtol=0)


def test_stroke_jacobian_matches_finite_differences(model):
    q = random_poses(50)
    J = jacobians(model, q).J_s
    eps = 1e-6
    fd = np.stack([(inverse_kinematics(model, q + eps * np.eye(4)[k]).strokes
                    - inverse_kinematics(model, q - eps * np.eye(4)[k]).strokes) / (2 * eps) for k in range(4)], -1)
    assert np.abs(fd - J).max() / np.abs(J).max() < 1e-6


def test_J_pm_of_eq_10_inverts_the_twist_stroke_jacobian(model):
    """Eqs. 6-10 with q̇ read as the twist [ḣ, ω]: J_PM = J_fwd⁻¹·J_inv = (∂s/∂ν)⁻¹."""
    jac = jacobians(model, random_poses(300))
    ok = np.isfinite(jac.J_pm).all(axis=(1, 2))
    assert ok.mean() > 0.9
    prod = jac.J_pm[ok] @ jac.J_s_twist[ok]
    assert np.abs(prod - np.eye(4)).max() < 1e-8


def test_J_pm_maps_stroke_rates_to_the_twist(model):
    """Differentiate a real motion: ṡ from finite differences, ν from Ṙ·Rᵀ; ν = J_PM·ṡ."""
    q0 = random_poses(20)
    qd = RNG.normal(size=(20, 4)) * 0.3
    eps = 1e-6
    sd = (inverse_kinematics(model, q0 + eps * qd).strokes - inverse_kinematics(model, q0 - eps * qd).strokes) / (2 * eps)
    Rp, Rm = rotation_matrix(q0[:, 1:] + eps * qd[:, 1:]), rotation_matrix(q0[:, 1:] - eps * qd[:, 1:])
    W = (Rp - Rm) / (2 * eps) @ np.swapaxes(rotation_matrix(q0[:, 1:]), 1, 2)
    omega = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], -1)
    nu = np.column_stack([qd[:, 0], omega])
    assert np.allclose(euler_rates_to_twist(q0, qd), nu, atol=1e-8)
    jac = jacobians(model, q0)
    assert np.abs(np.einsum("nij,nj->ni", jac.J_pm, sd) - nu).max() < 1e-7
    # eq. 13-14's ω = φ̇ is wrong away from φ = 0: E differs from identity
    assert np.abs(euler_rate_matrix(q0[:, 1:]) - np.eye(3)).max() > 0.05


def test_eq_20_slider_rate(model):
    """ḃ_i = −b_i (ω×r_i)·e_i / (r_i·e_i) (eq. 20) against finite differences."""
    q0 = random_poses(10)
    qd = RNG.normal(size=(10, 4))
    eps = 1e-6
    bd = (inverse_kinematics(model, q0 + eps * qd).slider_offsets
          - inverse_kinematics(model, q0 - eps * qd).slider_offsets) / (2 * eps)
    k = inverse_kinematics(model, q0)
    w = euler_rates_to_twist(q0, qd)[:, 1:]
    wr = np.cross(w[:, None, :], k.r)
    eq20 = -k.slider_offsets * np.einsum("nij,ij->ni", wr, model.e) / np.einsum("nij,ij->ni", k.r, model.e)
    assert np.abs(eq20 - bd).max() < 1e-7


def test_symmetry_quarter_turn():
    """(a, α) and (a, π/2 − α) are the same machine turned 90° about z (docs/model.md, "Frames and geometry")."""
    a, al = 0.9, 0.35
    m1, m2 = make_model(a, al), make_model(a, math.pi / 2 - al)
    q = random_poses(100)
    # Turning machine 1 by Rz(90°) maps e_i → e_{i+1} and R·r_mp,i → (Rz·R·Rzᵀ)·r'_mp,i+1 of machine 2.
    from scipy.spatial.transform import Rotation
    Rz = rotation_matrix(np.array([0.0, 0.0, math.pi / 2]))
    R2 = Rz @ rotation_matrix(q[:, 1:]) @ Rz.T
    phi2 = Rotation.from_matrix(R2).as_euler("ZYX")[:, ::-1]
    s1 = inverse_kinematics(m1, q).strokes
    s2 = inverse_kinematics(m2, np.column_stack([q[:, 0], phi2])).strokes
    assert np.array_equal(np.isnan(s2), np.isnan(np.roll(s1, 1, axis=1)))
    assert np.nanmax(np.abs(s2 - np.roll(s1, 1, axis=1))) < 1e-12


def test_alpha_pi_4_singular_at_untilted_poses():
    m = make_model(0.7, math.pi / 4)
    q = np.column_stack([np.linspace(1.5, 2.1, 7), np.zeros(7), np.zeros(7), np.linspace(-0.5, 0.5, 7)])
    jac = jacobians(m, q)
    assert np.all(jac.kci < 1e-10)
    # heave and yaw change all four strokes alike → rank-deficient J_s_twist
    assert np.all(np.linalg.matrix_rank(jac.J_s_twist, tol=1e-9) < 4)


def test_constraints_named(model):
    q = np.array([[1.9, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [1.9, 0.8, 0.0, 0.0]])
    c = evaluate_constraints(model, q)
    assert c.violated.shape == (3, len(CONSTRAINT_NAMES))
    assert "stroke_min" in c.names(1)
    assert "platform_tilt" in c.names(2)
    # the tilt angle equals acos(cos φx cos φy)
    assert math.isclose(c.tilt[2], 0.8, rel_tol=1e-12)


def test_constraints_agree_with_definitions(model):
    q = random_poses(2000, h=(1.3, 2.3), ang=0.6)
    k = inverse_kinematics(model, q)
    c = evaluate_constraints(model, q, kin=k)
    with np.errstate(invalid="ignore"):
        smin = (k.strokes < model.s_min).any(1)
        bmax = (k.slider_offsets > model.b_max).any(1)
    assert np.array_equal(c.violated[:, CONSTRAINT_NAMES.index("stroke_min")], smin)
    assert np.array_equal(c.violated[:, CONSTRAINT_NAMES.index("slider_max")], bmax)
    feas = c.feasible
    assert feas.any() and not feas.all()
    jac = jacobians(model, q[feas])
    assert np.all(jac.kci >= model.kci_min)


@pytest.mark.parametrize("bad", [[[np.nan, 0, 0, 0]], [[1.9, 0, 0]], [[-1.0, 0, 0, 0]], [[1.9, 0, math.pi / 2, 0]]])
def test_bad_poses(model, bad):
    with pytest.raises(ValueError, match="q"):
        inverse_kinematics(model, bad)


def test_forward_kinematics_roundtrip(model):
    q = random_poses(40, h=(1.8, 2.0), ang=0.15)
    s = inverse_kinematics(model, q).strokes
    fk = forward_kinematics(model, s, q0=q + 0.03)
    assert fk.converged.all()
    assert np.abs(fk.q - q).max() < 1e-9
    # from the default initial pose
    fk2 = forward_kinematics(model, s[:5])
    assert fk2.converged.all()
    assert np.abs(inverse_kinematics(model, fk2.q).strokes - s[:5]).max() < 1e-10


def test_forward_kinematics_reports_unreachable(model):
    fk = forward_kinematics(model, [[0.1, 0.1, 5.0, 5.0]])
    assert not fk.converged[0] and fk.residual[0] > 1e-3
    with pytest.raises(ValueError, match="s"):
        forward_kinematics(model, [[np.nan, 1, 1, 1]])


@pytest.mark.parametrize("design", [(0.83, 0.46), (0.96, 0.69), (1.4, 1.3), (0.5, 0.1)])
def test_compiled_constraints_equal_numpy_path(design):
    from rpsp import _fast
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    m = make_model(*design)
    q = np.column_stack([RNG.uniform(1.3, 2.3, 5000), RNG.uniform(-0.8, 0.8, (5000, 2)), RNG.uniform(-3, 3, 5000)])
    fast = evaluate_constraints(m, q)
    ref = evaluate_constraints(m, q, kin=inverse_kinematics(m, q))
    assert np.array_equal(fast.violated, ref.violated)
    assert np.array_equal(fast.feasible, ref.feasible)
    assert np.allclose(fast.tilt, ref.tilt, atol=1e-12)
    assert np.allclose(fast.joint_angle, ref.joint_angle, atol=1e-9, equal_nan=True)
    if design == (0.83, 0.46):
        assert fast.feasible.any()


def test_compiled_kci_equals_numpy_path():
    from rpsp import _fast
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    for design in [(0.83, 0.46), (0.96, 0.69), (0.7, math.pi / 4 - 0.01)]:
        m = make_model(*design)
        q = random_poses(400, h=(1.5, 2.2), ang=0.5)
        ref = jacobians(m, q).kci
        assert np.allclose(_fast.kci_fast(m, q), ref, rtol=1e-9, atol=1e-12)


# ---- audit regressions ---------------------------------------------------------------------------------
#: starts from which the fixed damping 1e-9 left J^T J (||.||_F up to 2.1e9) exactly singular: LinAlgError
FAR_STARTS = [
    [2.1179737789356254, 2.1480780538192032, 1.4513697695987107, -0.38523938497166377],
    [2.9930248394730277, -2.291419599735837, 0.6432389368515614, -1.9015613755063232],
    [1.3106360164665165, 0.9572992306297023, 0.559539622849482, -2.8207420528032867],  # the audit's
]


@pytest.mark.parametrize("q0", FAR_STARTS)
def test_forward_kinematics_never_raises_from_far_starts(model, q0):
    s = inverse_kinematics(model, [1.95, 0.1, -0.05, 0.8]).strokes
    fk = forward_kinematics(model, s, q0=q0)  # raised LinAlgError("Singular matrix")
    assert fk.converged[0] == (fk.residual[0] <= 1e-10)
    if q0 is not FAR_STARTS[-1]:  # the audit's start raised on its machine only; the two others raise here
        assert not fk.converged[0] and fk.residual[0] > 1e-3


def test_forward_kinematics_far_starts_batched_with_a_good_one(model):
    """One bad start must not take the batch down (np.linalg.solve raises for the whole stack)."""
    q_true = np.array([1.95, 0.1, -0.05, 0.8])
    s = inverse_kinematics(model, q_true).strokes
    starts = np.array(FAR_STARTS + [[1.9, 0.1, 0.0, 0.7]])
    fk = forward_kinematics(model, np.repeat(s, len(starts), axis=0), q0=starts)
    assert fk.converged.tolist() == [False, False, False, True]
    assert np.abs(fk.q[-1] - q_true).max() < 1e-9
    assert not fk.singular[-1]


def test_forward_kinematics_flags_singular_solutions():
    """alpha = pi/4, untilted: heave and yaw change all four strokes alike, so the strokes of one pose are
    reached by others too; a 'converged' answer there is flagged singular (KCI below singular_kci)."""
    from rpsp.kinematics import SINGULAR_KCI
    m = make_model(0.7, math.pi / 4)
    s = inverse_kinematics(m, [1.9, 0.0, 0.0, 0.0]).strokes
    starts = np.array([[1.85, 0.0, 0.0, 0.1], [1.9, 0.0, 0.0, 0.3], [1.92, 0.01, 0.0, -0.2]])
    fk = forward_kinematics(m, np.repeat(s, 3, axis=0), q0=starts)
    assert fk.converged.all() and fk.singular.all() and fk.singular_kci == SINGULAR_KCI == 1e-9
    assert np.all(fk.kci < 1e-15)
    assert np.ptp(fk.q[:, 0]) > 0.5  # three different heaves, one stroke set
    # a regular design: nothing flagged
    m1 = make_model(0.83, 0.46)
    q = random_poses(20, h=(1.8, 2.0), ang=0.15)
    fk1 = forward_kinematics(m1, inverse_kinematics(m1, q).strokes, q0=q + 0.03)
    assert fk1.converged.all() and not fk1.singular.any() and np.all(fk1.kci >= m1.kci_min)


def test_pose_data_is_the_kinematics_and_jacobians_of_one_pass(model, monkeypatch):
    """pose_data: one geometry pass gives inverse_kinematics and jacobians (to the last bit), and the
    constraints evaluated from it equal the numpy path's (KCI read, not recomputed)."""
    from rpsp import _fast, geometry, kinematics
    from rpsp._jet import CHUNK
    from rpsp.kinematics import pose_data
    from tests._support import assert_close

    q = np.column_stack([RNG.uniform(1.8, 2.1, CHUNK + 50), RNG.uniform(-0.3, 0.3, (CHUNK + 50, 2)),
                         RNG.uniform(-1.2, 1.2, CHUNK + 50)])
    kin, jac = inverse_kinematics(model, q), jacobians(model, q)
    passes = []
    monkeypatch.setattr(kinematics, "geometry", lambda *a: passes.append(1) or geometry.geometry(*a))
    monkeypatch.setattr(_fast, "kci_fast", lambda *a: pytest.fail("the KCI is computed a second time"))
    data = pose_data(model, q)
    cons = evaluate_constraints(model, q, data=data)
    assert len(passes) == 2  # one per chunk of CHUNK poses
    for a, b in ((data.kin, kin), (data.jac, jac)):
        for name, x in vars(b).items():
            assert_close(getattr(a, name), x, rtol=1e-12, what=name)
    assert inverse_kinematics(model, q, data=data) is data.kin and jacobians(model, q, data=data) is data.jac
    monkeypatch.undo()
    ref = evaluate_constraints(model, q, kin=kin)  # its KCI from the compiled kernel when numba is there
    assert cons.feasible.any()
    assert np.array_equal(cons.violated, ref.violated)
    assert_close(cons.kci, ref.kci, rtol=1e-9, what="kci")  # the kernel's tolerance (test above)
    assert_close(cons.kci, np.where(np.isnan(ref.kci), np.nan, jac.kci), rtol=1e-12, what="kci = the Jacobians'")
