"""Objectives V_T, Γ_pt (issue 4): coarse grids, a few designs, so the module runs in ~1-2 min."""

import math

import numpy as np
import pytest

from rpsp.dynamics import leg_power, leg_power_tensor
from rpsp.model import TABLE_I_DESIGNS, make_model
from rpsp.objectives import (MAX_GRID_POINTS, MAX_N_H, MAX_N_PHI, RESOLUTIONS, Resolution, design_cache_key,
                             evaluate_design, feasible_set, lambda_pt, lambda_slice, maximise_power,
                             resolve_resolution, sweep)
from rpsp.objectives.power import MONOMIALS, cubic_form, cubic_gradient, monomial_coefficients
from rpsp.objectives.workspace import evaluate_points

NOKCI = {"kci_min": 0.0}
COARSE = "coarse"


@pytest.fixture(scope="module")
def table_nokci():
    return {n: evaluate_design(make_model(a, al, params=NOKCI), COARSE) for n, (a, al) in TABLE_I_DESIGNS.items()}


def _poses(model, n, seed=0):
    q = feasible_set(model, COARSE).feasible_poses()
    rng = np.random.default_rng(seed)
    return q[rng.permutation(len(q))[:n]]


# --- resolutions and bad input -------------------------------------------------------------------

def test_resolution_presets_and_caps():
    assert resolve_resolution("standard") == RESOLUTIONS["standard"]
    assert resolve_resolution({"n_h": 8, "n_phi": 10}) == Resolution(8, 10)
    for bad, word in [({"n_h": MAX_N_H + 1, "n_phi": 10}, "64"), ({"n_h": 10, "n_phi": MAX_N_PHI + 1}, "96"),
                      ({"n_h": 64, "n_phi": 96}, "MAX_GRID_POINTS"), ("ultra", "unknown"),
                      ({"n_h": 1.5, "n_phi": 8}, "n_h"), ({"n_h": float("nan"), "n_phi": 8}, "n_h"),
                      ({"n_h": 8}, "n_phi")]:
        with pytest.raises(ValueError, match=word):
            resolve_resolution(bad)
    assert 64 * 96 ** 3 > MAX_GRID_POINTS


@pytest.mark.parametrize("D", [0.0, -1.0, float("nan"), float("inf"), "x"])
def test_bad_D(D):
    with pytest.raises(ValueError, match="D"):
        evaluate_design(make_model(0.83, 0.46), COARSE, D=D)


def test_bad_options():
    m = make_model(0.83, 0.46)
    with pytest.raises(ValueError, match="convention"):
        evaluate_design(m, COARSE, convention="rates")
    with pytest.raises(ValueError, match="volume_mode"):
        evaluate_design(m, COARSE, volume_mode="3d")
    with pytest.raises(ValueError, match="MAX_N_PHI|96"):
        evaluate_design(m, {"n_h": 8, "n_phi": 200})


def test_cache_key_stable_and_distinct():
    m = make_model(0.83, 0.46)
    k = design_cache_key(m, "coarse", 1.0, "twist", "4d")
    assert k == design_cache_key(make_model(0.83, 0.46), "coarse")
    grid = {"n_h": RESOLUTIONS["coarse"].n_h, "n_phi": RESOLUTIONS["coarse"].n_phi}
    # the preset refines to its tolerance, its grid given explicitly does not: two keys
    assert k != design_cache_key(m, grid) == design_cache_key(make_model(0.83, 0.46), RESOLUTIONS["coarse"])
    others = {design_cache_key(m, "standard"), design_cache_key(m, "coarse", 2.0),
              design_cache_key(m, "coarse", convention="euler"), design_cache_key(m, "coarse", volume_mode="literal"),
              design_cache_key(make_model(0.83, 0.46, params=NOKCI), "coarse")}
    assert k not in others and len(others) == 5


# --- λ_pt maximiser ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sample_tensors():
    out = []
    for a, al in [(0.5, math.pi / 4), (0.83, 0.46), (0.96, 0.69), (0.6, 1.2)]:
        m = make_model(a, al, params=NOKCI)
        q = _poses(m, 15, seed=1)
        out.append((m, q, leg_power_tensor(m, q)))
    return out


def test_cubic_form_matches_core_leg_power(sample_tensors):
    m, q, S = sample_tensors[1]
    rng = np.random.default_rng(3)
    nu = rng.normal(size=(len(q), 4))
    assert np.allclose(cubic_form(S, nu), leg_power(m, q, nu), rtol=1e-9, atol=1e-12)


def test_maximiser_stationary_and_beats_dense_search(sample_tensors):
    rng = np.random.default_rng(7)
    R = rng.normal(size=(100_000, 4))
    R /= np.linalg.norm(R, axis=1, keepdims=True)
    mon = (R[:, MONOMIALS[:, 0]] * R[:, MONOMIALS[:, 1]] * R[:, MONOMIALS[:, 2]]).T
    for m, q, S in sample_tensors:
        r = maximise_power(S)
        assert np.all(r.residual < 1e-7)
        u = r.nu / np.linalg.norm(r.nu, axis=1, keepdims=True)
        g = cubic_gradient(S, u)
        lam_mult = np.sum(g * u, axis=1) / 2  # eq. 89: ∇P = 2λν at ‖ν‖ = 1
        assert np.allclose(g, 2 * lam_mult[:, None] * u, atol=1e-7 * np.abs(g).max())
        assert np.allclose(cubic_form(S, u), r.lam)
        dense = np.abs(monomial_coefficients(S) @ mon).max(axis=1)
        assert np.all(dense <= r.lam * (1 + 1e-9)), (m, np.max(dense / r.lam))
        # |P| is odd: the minimum over the sphere is −λ
        assert np.all(r.lam > 0)


def test_power_maximum_is_lambda_pt_with_its_maximiser(monkeypatch):
    """power_maximum: λ_pt (the same numbers as lambda_pt), the maximiser on ‖ν‖ = D where P_trans(ν) = λ_pt,
    its residual and iterations, joined over chunks (a chunk of 7 poses here)."""
    from rpsp.objectives import evaluate as ev
    from rpsp.objectives import power_maximum
    m = make_model(0.83, 0.46)
    q = _poses(m, 20)
    D = 1.7
    whole = power_maximum(m, q, D=D)
    monkeypatch.setattr(ev, "POWER_CHUNK", 7)
    pm = power_maximum(m, q, D=D)
    for name in ("lam", "nu", "residual"):
        assert np.array_equal(getattr(pm, name), getattr(whole, name)), name
    assert np.array_equal(pm.lam, lambda_pt(m, q, D=D))
    assert np.allclose(np.linalg.norm(pm.nu, axis=1), D, rtol=1e-12)
    assert np.allclose(leg_power(m, q, pm.nu), pm.lam, rtol=1e-9)
    assert np.all(pm.residual < 1e-8) and pm.iterations >= 1
    assert type(lambda_pt(m, q)) is np.ndarray


def test_lambda_scales_as_D_cubed():
    m = make_model(0.83, 0.46)
    q = _poses(m, 20)
    l1 = lambda_pt(m, q, D=1.0)
    for D in (0.5, 2.0, 3.7):
        assert np.allclose(lambda_pt(m, q, D=D), D ** 3 * l1, rtol=1e-10)
    e1 = evaluate_design(m, COARSE, D=1.0)
    e2 = evaluate_design(m, COARSE, D=2.0)
    assert e2.gamma_pt == pytest.approx(8 * e1.gamma_pt, rel=1e-10)
    assert e2.volume == e1.volume


# --- workspace -----------------------------------------------------------------------------------

def test_box_has_no_feasible_cell_on_its_faces():
    for a, al in [(0.5, math.pi / 4), (0.83, 0.46), (0.45, 0.1)]:
        m = make_model(a, al, params=NOKCI)
        ws = feasible_set(m, COARSE)
        assert ws.n_feasible > 0
        assert not any(ws.touches_faces().values())
        # the layer just outside each h / φz face is empty too, and φx, φy cannot pass ±γ_max (tilt)
        (i0, i1), (j0, j1), (l0, l1), (k0, k1) = ws.box
        J, L = np.meshgrid(np.arange(j0, j1), np.arange(l0, l1), indexing="ij")
        ring = []
        for i in (i0 - 1, i1):
            K = np.arange(k0 - 1, k1 + 1)
            ring.append(np.stack(np.broadcast_arrays(i, J[..., None], L[..., None], K), -1).reshape(-1, 4))
        for k in (k0 - 1, k1):
            I = np.arange(i0, i1)
            ring.append(np.stack(np.broadcast_arrays(I[:, None, None], J[None], L[None], k), -1).reshape(-1, 4))
        b = evaluate_points(m, ws.lattice, np.concatenate(ring), with_violation=True)
        assert not b.geo.any()
        assert np.all(np.abs(ws.feasible_poses()[:, 1:3]) <= m.gamma_max)


def test_orders_of_magnitude_and_h_range(table_nokci):
    for name, e in table_nokci.items():
        assert not e.empty
        assert 0.005 < e.volume < 0.2, (name, e.volume)
        assert 1.0 < e.gamma_pt < 15, (name, e.gamma_pt)
        assert 1.425 - 1e-9 <= e.h_range[0] <= e.h_range[1] <= 2.2 + 1e-9
        d = e.to_dict()
        assert d["inv_volume"] == pytest.approx(1 / d["volume"]) and d["infeasibility"] == 0.0


def test_non_optimal_design_has_largest_volume_and_gamma(table_nokci):
    V = {n: e.volume for n, e in table_nokci.items()}
    G = {n: e.gamma_pt for n, e in table_nokci.items()}
    assert max(V, key=V.get) == "non_optimal"
    assert max(G, key=G.get) == "non_optimal"


def test_literal_volume_mode():
    m = make_model(0.83, 0.46)
    e4 = evaluate_design(m, COARSE)
    el = evaluate_design(m, COARSE, volume_mode="literal")
    lat = feasible_set(m, COARSE).lattice
    assert el.n_feasible == e4.n_feasible
    assert el.volume == pytest.approx(e4.volume / lat.dh)


# --- empty workspaces ----------------------------------------------------------------------------

def test_alpha_quarter_pi_is_empty_with_default_kci_filter():
    for a in (0.5, 0.8):
        e = evaluate_design(make_model(a, math.pi / 4), COARSE)
        assert e.empty and e.empty_reason.startswith("kci")
        assert e.infeasibility > 0 and math.isfinite(e.infeasibility)
        d = e.to_dict()
        assert d["inv_volume"] is None and d["gamma_pt"] is None and d["volume"] == 0.0


def test_paper_preset_empties_table_I_and_says_why():
    for name, (a, al) in TABLE_I_DESIGNS.items():
        e = evaluate_design(make_model(a, al, preset="paper"), COARSE)
        assert e.empty, name
        assert "kci" in e.empty_reason and "0.3" in e.empty_reason
        assert e.kci_max < 0.3
        assert e.infeasibility == pytest.approx(0.3 - e.kci_max)


def test_geometrically_empty_design_reports_constraint_and_grows():
    e1 = evaluate_design(make_model(1.3, 0.5), COARSE)
    e2 = evaluate_design(make_model(1.5, 0.5), COARSE)
    for e in (e1, e2):
        assert e.empty and e.empty_reason.startswith("geometry") and math.isfinite(e.infeasibility)
    assert e2.infeasibility > e1.infeasibility > 0.05


def test_kci_filter_levels():
    """docs/model.md ("What the paper's numerical example becomes"): at kci_min 0.05 the four optimal
    designs keep a workspace; at 0.1 (0.96, 0.69), (0.99, 0.70) are empty."""
    for name in ("mogeo_1", "mogeo_2", "mopso_1", "mopso_2"):
        a, al = TABLE_I_DESIGNS[name]
        assert not evaluate_design(make_model(a, al), COARSE).empty
    for name in ("mogeo_2", "mopso_2"):
        a, al = TABLE_I_DESIGNS[name]
        assert evaluate_design(make_model(a, al, params={"kci_min": 0.1}), COARSE).empty


# --- symmetry and convergence --------------------------------------------------------------------

@pytest.mark.parametrize("a,al", [(0.6, 0.3), (0.83, 0.46)])
def test_mirror_designs_agree(a, al):
    """(a, α) and (a, π/2 − α) are one machine turned 90° about z. The lattice is not mapped onto itself
    by the pose map, so V_T and Γ_pt agree to the discretisation error (which shrinks with resolution)."""
    res = {"n_h": 16, "n_phi": 24}
    e1 = evaluate_design(make_model(a, al, params=NOKCI), res)
    e2 = evaluate_design(make_model(a, math.pi / 2 - al, params=NOKCI), res)
    assert e1.volume == pytest.approx(e2.volume, rel=0.03)
    assert e1.gamma_pt == pytest.approx(e2.gamma_pt, rel=0.03)


def test_convergence_settles():
    m = make_model(0.83, 0.46, params=NOKCI)
    ev = [evaluate_design(m, {"n_h": n_h, "n_phi": n_phi}) for n_h, n_phi in [(8, 12), (16, 24), (24, 36)]]
    dV = [abs(ev[i + 1].volume - ev[i].volume) / ev[-1].volume for i in range(2)]
    dG = [abs(ev[i + 1].gamma_pt - ev[i].gamma_pt) / ev[-1].gamma_pt for i in range(2)]
    assert dV[1] < 0.05 and dG[1] < 0.05
    assert dV[1] < dV[0] + 0.01 and dG[1] < dG[0] + 0.01


def test_presets_meet_their_accuracy_against_the_reference():
    """`standard` within 2 %, `fine` within 0.5 % of the reference (the mean of the 48×64, 48×72 and 56×80
    grids) in V_T and Γ_pt, here for (0.96, 0.69) with the default KCI filter (every Table I design and ten
    random ones are in docs/objectives.md, from benchmarks/convergence_table.py)."""
    m = make_model(0.96, 0.69)
    ref = [evaluate_design(m, {"n_h": n_h, "n_phi": n_phi}) for n_h, n_phi in ((48, 64), (48, 72), (56, 80))]
    V, G = np.mean([e.volume for e in ref]), np.mean([e.gamma_pt for e in ref])
    std, fine = evaluate_design(m, "standard"), evaluate_design(m, "fine")
    assert abs(std.volume / V - 1) < 0.02 and abs(std.gamma_pt / G - 1) < 0.02
    assert abs(fine.volume / V - 1) < 0.005 and abs(fine.gamma_pt / G - 1) < 0.005


# --- slices and sweep ----------------------------------------------------------------------------

def test_lambda_slice_and_orientation_workspace():
    m = make_model(0.83, 0.46)
    s = lambda_slice(m, h=2.0, phi_z=0.78, n=21)
    assert s["lambda_pt"].shape == (21, 21)
    assert np.isfinite(s["lambda_pt"][s["feasible"]]).all() and np.isnan(s["lambda_pt"][~s["feasible"]]).all()
    assert s["feasible"].any()
    ws = feasible_set(m, COARSE)
    o = ws.orientation_workspace(2.0)
    assert o["points"].shape[1] == 3 and o["volume_rad3"] > 0
    assert sum(x["n_cells"] for x in ws.h_slices()) == ws.n_feasible


def test_sweep_symmetry_pareto_and_progress():
    seen = []
    r = sweep(3, 5, resolution={"n_h": 8, "n_phi": 12}, params=NOKCI, bounds=((0.5, 0.8), (0.0, math.pi / 2)),
              processes=2, progress=seen.append, use_symmetry=True)
    assert r.n_computed == 9 and r.mirrored.sum() == 6
    assert seen[-1] == pytest.approx(1.0)
    assert np.array_equal(r.volume, r.volume[:, ::-1])
    F = np.array([[r.evaluations[i].inv_volume, r.evaluations[i].gamma_pt] for i in r.pareto])
    ok = [e for e in r.evaluations if not e.empty]
    for e in ok:  # nothing dominates a Pareto point
        for f in F:
            assert not (e.inv_volume <= f[0] and e.gamma_pt <= f[1] and (e.inv_volume < f[0] or e.gamma_pt < f[1]))
    d = r.to_dict()
    assert len(d["designs"]) == 15
    # by default the mirror columns are computed: V_T differs (the Euler-angle measure is not invariant under
    # the quarter turn), Γ_pt agrees within discretisation error
    r2 = sweep(1, 3, resolution={"n_h": 8, "n_phi": 12}, params=NOKCI, bounds=((0.6, 0.6), (0.3, math.pi / 2 - 0.3)),
               processes=1)
    assert r2.n_computed == 3 and not r2.mirrored.any()
    assert r2.volume[0, 0] != r2.volume[0, 2] and r2.volume[0, 0] == pytest.approx(r2.volume[0, 2], rel=0.06)


def test_compiled_maximiser_equals_numpy_reference(sample_tensors):
    from rpsp import _fast
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    for m, q, S in sample_tensors:
        a = maximise_power(S, backend="numpy")
        b = maximise_power(S, backend="numba")
        assert np.allclose(a.lam, b.lam, rtol=1e-10, atol=0)
        assert np.all(b.residual < 1e-7)


def test_box_grows_in_phi_x_and_phi_y_until_the_proven_bound():
    """Regression: the probe's box once truncated φx at 40×56 for (0.9, 0.35), losing 13 % of V_T."""
    m = make_model(0.9, 0.35, params=NOKCI)
    ws = feasible_set(m, {"n_h": 40, "n_phi": 56})
    assert not any(ws.touches_faces().values())
    (_, _), (j0, j1), (l0, l1), _ = ws.box
    g = ws.geo
    assert j0 == 0 or not g[:, 0].any()
    assert j1 == 56 or not g[:, -1].any()
    v_fine = ws.n_feasible * ws.lattice.cell_volume
    v_std = feasible_set(m, {"n_h": 32, "n_phi": 44}).n_feasible * ws.lattice.cell_volume * (56 / 44) ** 3 * (40 / 32)
    assert abs(v_fine / v_std - 1) < 0.02


def test_supersampled_standard_within_2_percent_of_fine():
    """The boundary cells on a twice finer lattice: `standard` within 2 % of `fine` in V_T and Γ_pt (it was
    4.5 % with a plain count of cell centres for (0.96, 0.69), whose slider limit is a flat wall in φz)."""
    for a, al in [(0.96, 0.69), (0.83, 0.46)]:
        m = make_model(a, al)
        std, fine = evaluate_design(m, "standard"), evaluate_design(m, "fine")
        assert abs(std.volume / fine.volume - 1) < 0.02
        assert abs(std.gamma_pt / fine.gamma_pt - 1) < 0.02
        cnt = evaluate_design(m, "standard", estimator="centres")
        assert cnt.n_feasible == std.n_feasible
    with pytest.raises(ValueError, match="estimator"):
        evaluate_design(make_model(0.83, 0.46), COARSE, estimator="bogus")


@pytest.mark.parametrize("a, alpha, kci_min", [(0.83, 0.46, 0.05), (0.5, math.pi / 4, 0.0), (0.96, 0.69, 0.3)])
def test_compiled_grid_and_point_kernels_equal_the_numpy_constraints(a, alpha, kci_min):
    """The lattice kernel (feasible_set's box) and the sub-point kernel give exactly the numpy path's
    feasibility and KCI (rpsp.kinematics.evaluate_constraints with explicit kinematics)."""
    from rpsp import _fast
    from rpsp.kinematics import evaluate_constraints, inverse_kinematics
    from rpsp.objectives.workspace import Lattice, evaluate_grid
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    m = make_model(a, alpha, params={"kci_min": kci_min})
    lat = Lattice.for_model(m, resolve_resolution({"n_h": 8, "n_phi": 12}))
    axes = (np.arange(0, 9), np.arange(12), np.arange(12), np.arange(-14, 14))
    geo, feas, kci = evaluate_grid(m, lat, axes)
    grids = np.meshgrid(*axes, indexing="ij")
    q = np.stack([lat.h(grids[0]), lat.phi_xy(grids[1]), lat.phi_xy(grids[2]), lat.phi_z(grids[3])], -1).reshape(-1, 4)
    with np.errstate(all="ignore"):
        c = evaluate_constraints(m, q, kin=inverse_kinematics(m, q), with_kci=True)
    ref_geo = ~c.violated[:, :7].any(axis=1)
    assert ref_geo.sum() > 50 and (~ref_geo).sum() > 50
    assert np.array_equal(geo.reshape(-1), ref_geo)
    assert np.array_equal(feas.reshape(-1), c.feasible)
    k = kci.reshape(-1)
    assert np.allclose(k[ref_geo], c.kci[ref_geo], rtol=1e-5, atol=1e-7)  # float32 storage
    assert np.all(np.isnan(k[~ref_geo]))
    # the 16 sub-points of off-lattice cells, generated inside the kernel in meshgrid order
    rng = np.random.default_rng(5)
    qr = q[rng.choice(len(q), 3000)] + rng.uniform(-0.5, 0.5, (3000, 4)) * [lat.dh, lat.dphi, lat.dphi, lat.dphi]
    step = np.array([lat.dh, lat.dphi, lat.dphi, lat.dphi])
    offs = np.array(np.meshgrid(*[[-0.25, 0.25]] * 4, indexing="ij")).reshape(4, -1).T
    qs = (qr[:500, None, :] + offs[None] * step).reshape(-1, 4)
    with np.errstate(all="ignore"):
        cs = evaluate_constraints(m, qs, kin=inverse_kinematics(m, qs), with_kci=kci_min > 0)
    assert np.array_equal(_fast.subcells_feasible(m, qr[:500], step).reshape(-1), cs.feasible)
    if kci_min > 0.1:
        assert (cs.violated[:, 7] & ~cs.violated[:, :7].any(axis=1)).any()  # KCI alone rejects some


def test_grown_box_reuses_its_evaluation_exactly():
    """A box that grows evaluates only its new slabs; the result equals evaluating the final box afresh."""
    from rpsp.objectives.workspace import Lattice, evaluate_grid
    m = make_model(0.5, math.pi / 4, params=NOKCI)
    res = {"n_h": 24, "n_phi": 32}
    ws = feasible_set(m, res)
    assert ws.grow_steps >= 1  # this design's probe box is too small once at this grid
    lat = Lattice.for_model(m, resolve_resolution(res))
    g, f, k = evaluate_grid(m, lat, tuple(np.arange(lo, hi) for lo, hi in ws.box))
    assert np.array_equal(ws.geo, g) and np.array_equal(ws.feasible, f)
    assert np.array_equal(np.isnan(ws.kci), np.isnan(k)) and np.allclose(ws.kci[g], k[g])
    assert ws.n_evaluated < 2 * g.size


def test_compiled_maximiser_escapes_a_saddle_like_the_numpy_reference():
    """Regression: where the tangent Hessian is not negative definite the compiled refinement once took a
    crudely scaled gradient step, stalled, and returned a non-stationary point 0.7-0.8 % below λ_pt (2 of
    64,628 poses of (0.5, π/4) at 24×32). It now takes the saddle-free Newton step of the numpy reference."""
    m = make_model(0.5, math.pi / 4, params=NOKCI)
    q = np.array([[1.97761333, -0.01939255, 0.44602859, 0.64965033],
                  [2.01182667, -0.01939255, 0.44602859, 0.64965033]])
    S = leg_power_tensor(m, q)
    r, ref = maximise_power(S), maximise_power(S, backend="numpy")
    assert np.all(r.residual < 1e-8)
    assert np.allclose(r.lam, ref.lam, rtol=1e-12)
    assert np.allclose(r.lam, [0.8776147, 0.87476681], rtol=1e-6)


@pytest.mark.parametrize("a, alpha", [(1.464, 0.325), (0.776, 0.0), (1.2, 1.5), (0.83, 0.46)])
def test_compiled_probe_violations_equal_the_numpy_measure(a, alpha):
    """The report of a geometrically empty design (closest probe pose, violated constraints, infeasibility
    for the optimisers' G) comes from a compiled kernel; it equals violation_measure on numpy kinematics."""
    from rpsp import _fast
    from rpsp.objectives.workspace import Lattice, _probe_axes, probe_violations
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    m = make_model(a, alpha)
    lat = Lattice.for_model(m, resolve_resolution(COARSE))
    axes = _probe_axes(lat.nominal_box(), 2, 1)
    q, violated, viol = probe_violations(m, lat, axes)
    grids = np.meshgrid(*axes, indexing="ij")
    pb = evaluate_points(m, lat, np.stack([g.reshape(-1) for g in grids], axis=1), with_violation=True)
    assert len(q) == len(pb.q)
    assert np.array_equal(violated, pb.violated)  # same (C) order as the meshgrid of the numpy path
    assert np.allclose(viol, pb.violation, rtol=1e-12, atol=1e-11)
    assert (viol > 0).sum() > 100


def _report_from_arrays(m, lat, axes, chunk):
    """The probe report as it was computed before issue 16: grid_violations' per-pose arrays per chunk of
    ``chunk`` φz layers, np.argmin per chunk, the first chunk of least violation."""
    from rpsp import _fast
    from rpsp.kinematics import CONSTRAINT_NAMES
    best, counts, n = None, np.zeros(7, dtype=np.int64), 0
    for s0 in range(0, len(axes[3]), chunk):
        ax = axes[:3] + (axes[3][s0:s0 + chunk],)
        V7, viol = _fast.grid_violations(m, lat.h(ax[0]), lat.phi_xy(ax[1]), lat.phi_xy(ax[2]), lat.phi_z(ax[3]))
        counts += V7.sum(axis=0)
        n += len(viol)
        k = int(np.argmin(viol))
        i, j, l, kk = np.unravel_index(k, tuple(len(a) for a in ax))
        if best is None or viol[k] < best["violation"]:
            best = {"violation": float(viol[k]), "q": [float(lat.h(ax[0][i])), float(lat.phi_xy(ax[1][j])),
                                                        float(lat.phi_xy(ax[2][l])), float(lat.phi_z(ax[3][kk]))],
                    "violated": [nm for nm, v in zip(CONSTRAINT_NAMES, list(V7[k]) + [False]) if v]}
    best.update(counts={nm: int(c) for nm, c in zip(CONSTRAINT_NAMES, list(counts) + [0])}, n_probe=n)
    return best


@pytest.mark.parametrize("a, alpha, gamma", [(1.5, 1.5, None), (1.2, 0.8, None), (1.464, 0.325, None),
                                             (0.83, 0.46, 0.05)])
@pytest.mark.parametrize("chunk_cells", [None, 10_000])
def test_the_one_kernel_probe_report_is_the_per_pose_arrays_report(monkeypatch, a, alpha, gamma, chunk_cells):
    """The probe report of an empty design comes from one kernel that keeps per chunk only its least
    violation and evaluates the measure only where an arccos-free lower bound does not rule a pose out; it is
    the report of the per-pose arrays exactly (pose, excess, violated constraints, counts), in one chunk or
    in many. A design with a geometrically feasible pose gets from it the grid kernel's geo."""
    from rpsp import _fast
    from rpsp.objectives import workspace as w
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    if chunk_cells:
        monkeypatch.setattr(w, "PROBE_CHUNK", chunk_cells)
    m = make_model(a, alpha, params=None if gamma is None else {"gamma_max": gamma})
    lat = w.Lattice.for_model(m, resolve_resolution(COARSE))
    for st, off in ((2, 1), (1, 0)):
        axes = w._probe_axes(lat.nominal_box(), st, off)
        got = w._probe_report(m, lat, axes)
        assert got == _report_from_arrays(m, lat, axes, w._probe_chunk_layers(axes)), (st, got)
    ok = make_model(0.83, 0.46)  # a workspace: geo as the grid kernel's, from any pose on
    lat = w.Lattice.for_model(ok, resolve_resolution(COARSE))
    axes = w._probe_axes(lat.nominal_box(), 1, 0)
    f = (lat.h(axes[0]), lat.phi_xy(axes[1]), lat.phi_xy(axes[2]), lat.phi_z(axes[3]))
    geo = _fast.probe_report(ok, *f, 7)[0]
    assert geo.any() and np.array_equal(geo, _fast.grid_constraints(ok, *f)[0])
    assert np.array_equal(_fast.grid_geo(ok, *f), geo)


def test_a_sliver_thinner_than_the_grid_is_an_empty_result_not_a_division_by_zero():
    """Regression (found by the optimiser benchmark): (0.879, 0.820) with the KCI filter has 4 feasible cell
    centres at `coarse` but no feasible sub-point, so the supersampled V_T is 0; 1/V_T raised
    ZeroDivisionError. It is now an empty result that says why, with a small positive infeasibility."""
    # (the boundary sub-points are randomly shifted since OBJECTIVES_VERSION 5: this sliver now shows a feasible
    # sub-point at `coarse`, V_T ≈ 2.8e-6 with a ±200 % error bar; the empty branch stays tested when it occurs)
    e = evaluate_design(make_model(0.879, 0.820), {"n_h": 12, "n_phi": 16})
    if e.empty:
        assert e.volume == 0.0 and e.inv_volume is None and e.gamma_pt is None
        assert 0 < e.infeasibility < 1e-6
        assert e.empty_reason.startswith("resolution:") and "finer resolution" in e.empty_reason
        assert e.to_dict()["inv_volume"] is None
    else:
        assert 0 < e.volume < 1e-4 and math.isfinite(e.inv_volume) and e.volume_rel_error > 0.5
    n = evaluate_design(make_model(0.879, 0.820), COARSE)  # the preset says it could not meet its tolerance
    assert n.empty or (n.tolerance_met is False and any("not met" in s for s in n.notes))
