"""The geometry (rpsp.geometry): rotations and skew maps by their identities, the jets of every point against
finite differences of the positions, closed-form values at the untilted pose, and the body frames."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from rpsp._jet import Jet
from rpsp.geometry import (angular_velocity_acceleration, block_frames, euler_rate_matrix, geometry, hat,
                           leg_angular, leg_frames, pose_jets_euler, pose_jets_twist, rotation_jet,
                           rotation_matrix, vee)
from rpsp.model import make_model
from tests._support import assert_close

RNG = np.random.default_rng(2024)
EPS = 1e-5
#: Step of the second differences: rounding grows as 1/step², truncation as step² (best near 1e-4 here).
EPS2 = 1e-4


@pytest.fixture(scope="module")
def model():
    return make_model(0.83, 0.46)


def poses(n):
    return np.column_stack([RNG.uniform(1.6, 2.1, n), RNG.uniform(-0.3, 0.3, (n, 3))])


def positions(model, q):
    """Every geometry field's value at poses q (N, 4), without derivatives."""
    g = geometry(model, *pose_jets_euler(q))
    return {k: getattr(g, k).c0 for k in ("h", "R", "r", "re", "b", "C", "B", "s", "f")}


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    i, j = [k for k in range(3) if k != axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    sign = 1.0 if axis != 1 else -1.0  # Ry has +sin in (0, 2)
    R[..., j, i] = sign * s
    R[..., i, j] = -sign * s
    return R


def test_rotation_is_rz_ry_rx_and_orthonormal():
    phi = RNG.uniform(-1.2, 1.2, (50, 3))
    R = rotation_matrix(phi)
    ref = _elementary(2, phi[:, 2]) @ _elementary(1, phi[:, 1]) @ _elementary(0, phi[:, 0])
    assert_close(R, ref, atol=1e-15)
    assert_close(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-15)
    assert_close(np.linalg.det(R), np.ones(50), rtol=1e-14)
    assert np.array_equal(rotation_matrix(np.zeros(3)), np.eye(3))


def test_hat_vee():
    w, x = RNG.normal(size=(20, 3)), RNG.normal(size=(20, 3))
    W = hat(w)
    assert_close((W @ x[..., None])[..., 0], np.cross(w, x), rtol=1e-14, atol=1e-15)
    assert_close(W, -np.swapaxes(W, 1, 2))
    assert np.array_equal(vee(W), w)
    S = RNG.normal(size=(20, 3, 3))
    assert_close(vee(S + np.swapaxes(S, 1, 2)), np.zeros((20, 3)), atol=1e-15)


def test_euler_rate_matrix_gives_the_angular_velocity():
    phi, phid = RNG.uniform(-0.8, 0.8, (30, 3)), RNG.normal(size=(30, 3))
    Rd = (rotation_matrix(phi + EPS * phid) - rotation_matrix(phi - EPS * phid)) / (2 * EPS)
    w_fd = vee(Rd @ np.swapaxes(rotation_matrix(phi), 1, 2))
    E = euler_rate_matrix(phi)
    assert_close((E @ phid[..., None])[..., 0], w_fd, rtol=1e-8, atol=1e-9)
    assert_close(np.linalg.det(E), np.cos(phi[:, 1]), rtol=1e-13)  # singular at cos φy = 0


def test_rotation_jet_matches_finite_differences():
    phi, d1, d2 = RNG.uniform(-0.8, 0.8, (10, 3)), RNG.normal(size=(10, 3)), RNG.normal(size=(10, 3))
    R = rotation_jet(Jet(phi, d1, d2))

    def at(t):
        return rotation_matrix(phi + d1 * t + d2 * t * t)

    assert_close(R.c1, (at(EPS) - at(-EPS)) / (2 * EPS), rtol=1e-7, atol=1e-9)
    assert_close(R.c2, (at(EPS2) - 2 * at(0.0) + at(-EPS2)) / (2 * EPS2 * EPS2), rtol=1e-6, atol=1e-6)


def test_untilted_pose_has_the_closed_form_values(model):
    h = 1.9
    g = positions(model, np.array([[h, 0.0, 0.0, 0.0]]))
    a, al = model.a, model.alpha
    assert_close(g["r"][0], model.r_mp)
    assert_close(g["re"][0], [math.cos(al), math.sin(al)] * 2, rtol=1e-15)
    b1, b2 = a / math.cos(al), a / math.sin(al)
    assert_close(g["b"][0], [b1, b2, b1, b2], rtol=1e-15)
    s1, s2 = math.hypot(a * math.tan(al), h), math.hypot(a / math.tan(al), h)
    assert_close(g["s"][0], [s1, s2, s1, s2], rtol=1e-15)
    assert_close(g["C"][0], [0.0, 0.0, h])
    assert_close(g["B"][0, 0], [a, -a * math.tan(al), h], rtol=1e-15)


def test_points_meet_the_joint_constraints(model):
    q = poses(100)
    g = positions(model, q)
    d = g["B"] - model.A
    assert_close(np.einsum("nij,ij->ni", d, model.e), np.zeros((100, 4)), atol=1e-14)  # in the R joint's plane
    assert_close(np.linalg.norm(d, axis=-1), g["s"], rtol=1e-14)
    assert_close(g["f"] * g["s"][..., None], d, rtol=1e-13, atol=1e-15)
    assert_close(g["B"], g["C"][:, None] + g["b"][..., None] * g["r"], rtol=1e-14, atol=1e-15)
    assert_close(g["r"], np.einsum("nab,ib->nia", g["R"], model.r_mp), atol=1e-15)
    assert_close(g["re"], np.einsum("nij,ij->ni", g["r"], model.e), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("field", ["h", "R", "r", "re", "b", "C", "B", "s", "f"])
def test_geometry_jets_match_finite_differences(model, field):
    """Along q(t) = q + q̇·t + ½·q̈·t² every field's c1 is its velocity and 2·c2 its acceleration."""
    q, qd, qdd = poses(20), RNG.normal(size=(20, 4)) * 0.3, RNG.normal(size=(20, 4)) * 0.3
    g = geometry(model, *pose_jets_euler(q, qd, qdd))
    jet = getattr(g, field)

    def at(t):
        return positions(model, q + qd * t + 0.5 * qdd * t * t)[field]

    vel = (at(EPS) - at(-EPS)) / (2 * EPS)
    acc = (at(EPS2) - 2 * at(0.0) + at(-EPS2)) / (EPS2 * EPS2)
    assert_close(jet.c0, at(0.0), rtol=0.0, what=field)
    assert_close(jet.c1, vel, rtol=1e-7, atol=1e-8, what=f"{field} velocity")
    assert_close(jet.acc(), acc, rtol=1e-6, atol=2e-6, what=f"{field} acceleration")


def test_first_order_jets_along_many_directions(model):
    """c1 with a direction axis K: each direction's coefficients are those of a jet along it alone."""
    q, dirs = poses(7), RNG.normal(size=(3, 7, 4))
    g = geometry(model, *pose_jets_euler(q, dirs, order=1))
    assert g.s.c1.shape == (3, 7, 4) and g.s.c2 is None
    for k in range(3):
        gk = geometry(model, *pose_jets_euler(q, dirs[k], order=1))
        assert_close(g.s.c1[k], gk.s.c1, rtol=1e-15)
        assert_close(g.f.c1[k], gk.f.c1, rtol=1e-15, atol=1e-300)


def test_euler_angular_velocity_and_acceleration():
    q, qd, qdd = poses(15), RNG.normal(size=(15, 4)), RNG.normal(size=(15, 4))
    _, R = pose_jets_euler(q, qd, qdd)
    w, wd = angular_velocity_acceleration(R)

    def omega(t):
        return (euler_rate_matrix(q[:, 1:] + qd[:, 1:] * t + 0.5 * qdd[:, 1:] * t * t)
                @ (qd[:, 1:] + qdd[:, 1:] * t)[..., None])[..., 0]

    assert_close(w, omega(0.0), rtol=1e-13, atol=1e-14)
    assert_close(wd, (omega(EPS) - omega(-EPS)) / (2 * EPS), rtol=1e-7, atol=1e-8)
    assert angular_velocity_acceleration(pose_jets_euler(q)[1]) == (None, None)
    w1, wd1 = angular_velocity_acceleration(pose_jets_euler(q, qd, order=1)[1])
    assert_close(w1, w, rtol=1e-15) and wd1 is None


def test_constant_twist_jets():
    """R(t) = exp([ω]·t)·R: R.c1 = [ω]·R, 2·R.c2 = [ω]²·R, and the angular velocity is ω with ω̇ = 0."""
    q, nu = poses(10), RNG.normal(size=(10, 4))
    h, R = pose_jets_twist(q, nu)
    R0 = rotation_matrix(q[:, 1:])
    Rt = {t: np.stack([expm(hat(nu[n, 1:]) * t) @ R0[n] for n in range(10)]) for t in (-EPS, 0.0, EPS)}
    assert_close(R.c0, Rt[0.0], atol=1e-15)
    assert_close(R.c1, (Rt[EPS] - Rt[-EPS]) / (2 * EPS), rtol=1e-8, atol=1e-9)
    Rt.update({t: np.stack([expm(hat(nu[n, 1:]) * t) @ R0[n] for n in range(10)]) for t in (-EPS2, EPS2)})
    assert_close(R.acc(), (Rt[EPS2] - 2 * Rt[0.0] + Rt[-EPS2]) / EPS2 ** 2, rtol=1e-6, atol=1e-6)
    assert np.array_equal(h.c1, nu[:, 0]) and h.c2 is None
    w, wd = angular_velocity_acceleration(R)
    assert_close(w, nu[:, 1:], rtol=1e-13, atol=1e-14)
    assert_close(wd, np.zeros((10, 3)), atol=1e-13)


def test_legs_turn_about_their_r_joint_axes(model):
    q, qd, qdd = poses(12), RNG.normal(size=(12, 4)) * 0.3, RNG.normal(size=(12, 4)) * 0.3
    g = geometry(model, *pose_jets_euler(q, qd, qdd))
    w, wd = leg_angular(g.f)
    e = np.broadcast_to(model.e, w.shape)
    assert_close(np.cross(w, e), np.zeros_like(w), atol=1e-13)  # ω_i ∥ e_i
    assert_close(np.cross(w, g.f.c0), g.f.c1, rtol=1e-12, atol=1e-14)  # ḟ = ω × f

    def omega(t):
        gt = geometry(model, *pose_jets_euler(q + qd * t + 0.5 * qdd * t * t, qd + qdd * t, order=1))
        return leg_angular(gt.f)[0]

    assert_close(wd, (omega(EPS) - omega(-EPS)) / (2 * EPS), rtol=1e-6, atol=1e-7)
    assert leg_angular(geometry(model, *pose_jets_euler(q)).f) == (None, None)


def test_leg_and_block_frames_are_rotations(model):
    q = poses(25)
    g = positions(model, q)
    for F in (leg_frames(model, g["f"]), block_frames(g["r"], g["R"][:, :, 2])):
        assert F.shape == (25, 4, 3, 3)
        assert_close(np.swapaxes(F, -1, -2) @ F, np.broadcast_to(np.eye(3), F.shape), atol=1e-14)
        assert_close(np.linalg.det(F), np.ones((25, 4)), rtol=1e-14)
    Fl = leg_frames(model, g["f"])
    assert_close(Fl[..., 0], np.broadcast_to(model.e, Fl.shape[:-1]))  # x axis e_i
    assert_close(Fl[..., 2], g["f"])                                   # z axis along the leg
