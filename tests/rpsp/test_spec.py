"""Design to a specification (rpsp.spec, issue 14): the envelope check against a direct evaluation of its grid,
the margin's sign against containment (bisection on a half-width), the constraint slacks, the sizing against
the inverse dynamics it is built on, a sine duty cycle against its analytic stroke rates, the energy balance,
the limits at their boundary, an impossible spec, and the input checks (each naming the field)."""

import math

import numpy as np
import pytest

from rpsp import dynamics
from rpsp import trajectory as tr
from rpsp.kinematics import (CONSTRAINT_NAMES, constraint_slacks, evaluate_constraints, inverse_kinematics,
                             jacobians)
from rpsp.model import make_model
from rpsp.spec import (ENVELOPE_N_MAX, DutyCycle, Envelope, Limits, Spec, check_cycle, check_design,
                       check_envelope)
from tests._support import assert_close

M = make_model(0.83, 0.46)  # mogeo_1, preset default (kci_min 0.05)
CENTRE = [1.95, 0.0, 0.0, math.pi / 4]  # strokes 1.970 m there, the middle of [1.8, 2.2]
RNG = np.random.default_rng(14)


def sine(axis, amplitude, frequency=0.5, centre=CENTRE, duration=4.0):
    return {"kind": "sine", "axis": axis, "amplitude": amplitude, "frequency": frequency, "centre": list(centre),
            "duration": duration}


# ---- envelope -----------------------------------------------------------------------------------------
def test_a_box_inside_the_workspace_is_contained_with_positive_margin():
    env = Envelope(CENTRE, [0.05, 0.05, 0.05, 0.05], n=5)
    r = check_envelope(M, env)
    direct = evaluate_constraints(M, env.points())  # the compiled kernel's path, no shared data
    assert direct.feasible.all()
    assert r.contained and r.n_points == 625 and r.n_infeasible == 0 and r.violations == {}
    assert r.worst_constraints == [] and r.margin > 0.1  # 0.142: the strokes keep 14 % of their range
    assert r.binding_constraint in CONSTRAINT_NAMES


def test_a_box_past_the_stroke_limits_is_not_contained_and_counts_as_a_direct_evaluation():
    # heave 1.65..2.25 m at the centre's orientation: below s_min at the bottom, above s_max at the top
    env = Envelope(CENTRE, [0.3, 0.05, 0.05, 0.1], n=5)
    r = check_envelope(M, env)
    direct = evaluate_constraints(M, env.points(), with_kci=True)
    assert not r.contained and r.margin < 0
    assert r.n_infeasible == int((~direct.feasible).sum()) > 0
    assert r.violations == {n: int(c) for n, c in zip(CONSTRAINT_NAMES, direct.violated.sum(axis=0)) if c}
    assert {"stroke_min", "stroke_max"} <= set(r.violations)
    assert set(r.worst_constraints) & {"stroke_min", "stroke_max"}
    i = int(np.argmin(np.abs(env.points() - r.worst_pose).sum(axis=1)))
    assert r.worst_constraints == direct.names(i)


def test_a_heave_only_box_names_the_stroke_limit_it_crosses():
    r = check_envelope(M, Envelope(CENTRE, [0.2, 0.0, 0.0, 0.0], n=5))  # down to h = 1.75 m
    assert not r.contained and r.worst_constraints == ["stroke_min"] and r.violations == {"stroke_min": 125}
    assert r.worst_pose[0] == pytest.approx(1.75)
    s = inverse_kinematics(M, r.worst_pose).strokes[0]
    assert r.margin == pytest.approx((s.min() - M.s_min) / (M.s_max - M.s_min), rel=1e-12)


def test_margin_changes_sign_exactly_where_containment_does():
    """Bisection on the heave half-width between a contained (0.1 m) and a not contained (0.2 m) box: at
    every probe, margin >= 0 iff contained; at the bracket's ends (1e-12 m apart) the margin is ~0 on both
    sides (it is a distance to the limit, continuous, not just a sign)."""
    def probe(w):
        return check_envelope(M, Envelope(CENTRE, [w, 0.03, 0.03, 0.05], n=5))

    lo, hi = 0.1, 0.2
    assert probe(lo).contained and not probe(hi).contained
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        r = probe(mid)
        assert (r.margin >= 0) == r.contained, (mid, r.margin, r.contained)
        lo, hi = (mid, hi) if r.contained else (lo, mid)
        if hi - lo < 1e-12:
            break
    r_lo, r_hi = probe(lo), probe(hi)
    assert r_lo.contained and r_lo.margin >= 0 and not r_hi.contained and r_hi.margin < 0
    assert abs(r_lo.margin) < 1e-9 and abs(r_hi.margin) < 1e-9
    for w in np.linspace(0.0, 0.3, 31):  # and on a sweep across it
        r = probe(float(w))
        assert (r.margin >= 0) == r.contained


def test_slacks_are_negative_exactly_where_the_constraints_fail():
    q = np.column_stack([RNG.uniform(1.5, 2.3, 4000), RNG.uniform(-0.6, 0.6, 4000), RNG.uniform(-0.6, 0.6, 4000),
                         RNG.uniform(-1.0, 2.0, 4000)])
    for model in (M, make_model(0.96, 0.69), make_model(0.5, math.pi / 4, params={"kci_min": 0.0})):
        kin = inverse_kinematics(model, q)
        cons = evaluate_constraints(model, q, kin=kin, with_kci=True)
        S = constraint_slacks(model, kin, cons)
        evaluated = ~np.isnan(S)
        assert np.array_equal((S < 0) & evaluated, cons.violated & evaluated)
        assert evaluated[:, 0].all()  # slider_undefined always evaluated, so every row has a minimum
        assert np.array_equal(np.nanmin(S, axis=1) >= 0, cons.feasible)
        assert cons.feasible.any() and (~cons.feasible).any()
        ok = cons.feasible
        # the stated normalisations, at feasible poses
        assert_close(S[ok, 2], (model.s_max - kin.strokes[ok].max(axis=1)) / (model.s_max - model.s_min), rtol=1e-13)
        assert_close(S[ok, 5], (model.gamma_max - cons.tilt[ok]) / model.gamma_max, rtol=1e-13)
        k_scale = model.kci_min if model.kci_min > 0 else 1.0
        assert_close(S[ok, 7], (cons.kci[ok] - model.kci_min) / k_scale, rtol=1e-13, atol=1e-15)


# ---- duty cycles ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("design, traj, n", [
    ((0.96, 0.69), {"kind": "paper"}, 401),  # crosses a type-II singularity at t ≈ 0.5594 s
    ((0.83, 0.46), sine("phi_x", 0.05), 301),
    ((0.83, 0.46), {"kind": "samples", "t": [0.0, 0.5, 1.0, 1.5, 2.0, 2.5],
                    "q": [[1.95, 0.02 * k, -0.01 * k, 0.785 + 0.03 * k] for k in range(6)]}, 201),
])
def test_sizing_is_the_inverse_dynamics_it_is_built_on(design, traj, n):
    model = make_model(*design)
    c = check_cycle(model, DutyCycle("x", traj, n))
    trj = {"paper": lambda: tr.paper_trajectory(), "sine": lambda: tr.sine_trajectory(**{k: v for k, v in traj.items() if k != "kind"}),
           "samples": lambda: tr.spline_trajectory(traj["t"], traj["q"])}[traj["kind"]]()
    r = dynamics.inverse_dynamics(model, trj, n_samples=n)
    ok = ~r.near_singular
    F = r.forces[ok]
    assert np.array_equal(c.force_peak, np.abs(F).max(axis=0))
    assert np.array_equal(c.force_rms, np.sqrt(np.mean(F ** 2, axis=0)))
    assert np.array_equal(c.speed_peak, np.abs(r.stroke_rates).max(axis=0))
    assert np.array_equal(c.leg_power_peak, np.abs(r.powers[ok]).max(axis=0))
    assert float(np.max(c.force_peak)) == r.force_max_abs
    assert (c.power_peak, c.power_min) == (r.power_max, r.power_min)
    assert c.energy == float(np.trapezoid(r.power_total, r.t))
    assert c.kci_min == float(r.kci.min()) and c.singular_times == r.singular_times
    assert c.violations == r.violations and c.n_samples == n and c.n_near_singular == int(r.near_singular.sum())
    if traj["kind"] == "paper":
        assert len(c.singular_times) == 1 and abs(c.singular_times[0] - 0.5594) < 1e-3
        assert not c.meets_spec and any("singularity" in s for s in c.reasons)
        assert any("stroke_min" in s for s in c.reasons)  # eq. 98 leaves the paper's own stroke limits


@pytest.mark.parametrize("axis", tr.SINE_AXES)
def test_sine_peak_speed_is_amplitude_times_2_pi_f_through_J_s_at_the_centre(axis):
    A, f = 1e-4, 0.7
    c = check_cycle(M, DutyCycle(axis, sine(axis, A, f, duration=3.0), 401))
    j = tr.SINE_AXES.index(axis)
    J_s = jacobians(M, np.array(CENTRE)).J_s[0]
    expected = np.abs(J_s[:, j]) * A * 2 * math.pi * f
    assert_close(c.speed_peak, expected, rtol=1e-3, atol=1e-9 * A)
    assert c.meets_spec and c.exceeded == []


def test_sine_trajectory_derivatives_and_checks():
    trj = tr.sine_trajectory("phi_y", 0.1, 2.0, CENTRE, 1.5)
    t = np.linspace(0, 1.5, 37)
    q, qd, qdd = trj(t)
    w = 2 * math.pi * 2.0
    assert_close(q[:, 2], 0.1 * np.sin(w * t), rtol=1e-15, atol=1e-17)
    assert_close(q[:, [0, 1, 3]], np.broadcast_to(np.array(CENTRE)[[0, 1, 3]], (37, 3)), rtol=0)
    h = 1e-6
    assert_close(qd, (trj(t + h)[0] - trj(t - h)[0]) / (2 * h), rtol=1e-7, atol=1e-8)
    assert_close(qdd, (trj(t + h)[1] - trj(t - h)[1]) / (2 * h), rtol=1e-7, atol=1e-6)
    assert (trj.t_start, trj.t_end, trj.kind) == (0.0, 1.5, "sine")
    for kw, field in [({"axis": "x"}, "axis"), ({"amplitude": -1.0}, "amplitude"), ({"frequency": 0.0}, "frequency"),
                      ({"duration": float("inf")}, "duration"), ({"centre": [1.9, 0, 0]}, "centre"),
                      ({"axis": "h", "amplitude": 2.0}, "amplitude"), ({"axis": "phi_y", "amplitude": 1.6}, "amplitude"),
                      ({"centre": [1.9, 0, float("nan"), 0]}, "centre[2]")]:
        args = {"axis": "h", "amplitude": 0.1, "frequency": 1.0, "centre": [1.9, 0, 0, 0], "duration": 1.0, **kw}
        with pytest.raises(ValueError, match=rf"^traj\.{re_escape(field)}:"):
            tr.sine_trajectory(**args, name="traj")


def re_escape(s):
    import re
    return re.escape(s)


def test_energy_per_cycle_is_the_change_of_the_machine_energy():
    """Σ F_i·ṡ_i = d(T+U)/dt (no friction): the net energy over a cycle is the change of T + U (trapezoidal
    rule error only), the positive part is at least as large, and a whole number of sine periods nets ~0."""
    c = check_cycle(M, DutyCycle("roll", sine("phi_x", 0.05, 0.5, duration=4.0), 4001))
    r = dynamics.inverse_dynamics(M, tr.sine_trajectory("phi_x", 0.05, 0.5, CENTRE, 4.0), n_samples=4001)
    assert c.energy == pytest.approx(r.energy[-1] - r.energy[0], abs=1e-6 * c.energy_positive)
    assert abs(c.energy) < 1e-6 * c.energy_positive and c.energy_positive > 1.0
    assert c.energy_positive >= max(c.energy, 0.0) and c.power_min < 0 < c.power_peak
    up = check_cycle(M, DutyCycle("lift", {"kind": "samples", "t": [0, 1, 2, 3, 4, 5],
                                            "q": [[1.90 + 0.02 * k, 0, 0, math.pi / 4] for k in range(6)]}, 2001))
    mg = M.total_mass * M.g * 0.1  # lifting the machine by 0.1 m in 5 s (the PS leg and blocks rise too, ~all)
    assert up.energy > 0 and up.energy == pytest.approx(mg, rel=0.5)


def test_limits_at_their_boundary():
    cyc = DutyCycle("heave", sine("h", 0.05, 0.5), 401)
    free = check_cycle(M, cyc)
    exact = Limits(force_max=float(free.force_peak.max()), speed_max=float(free.speed_peak.max()),
                   power_max=float(free.leg_power_peak.max()))
    at = check_cycle(M, cyc, exact)
    assert at.within_limits and at.exceeded == [] and at.meets_spec
    below = Limits(**{k: v * (1 - 1e-9) for k, v in exact.to_dict().items()})
    over = check_cycle(M, cyc, below)
    assert not over.within_limits and over.exceeded == ["force_max", "speed_max", "power_max"]
    assert not over.meets_spec and len(over.reasons) == 3 and all("exceeds" in s for s in over.reasons)


def test_an_impossible_spec_is_an_answer_with_reasons():
    spec = Spec.from_dict({
        "envelope": {"centre": CENTRE, "half_widths": [0.4, 0.5, 0.5, 1.0], "n": 4},
        "duty_cycles": [{"name": "heave", "trajectory": sine("h", 0.05, 0.5)},
                        {"name": "paper", "trajectory": {"kind": "paper"}, "n_samples": 101}],
        "limits": {"force_max": 1.0, "speed_max": 1e-6, "power_max": 1e-3}})
    r = check_design(M, spec)
    assert not r.meets_spec
    assert r.reasons[0].startswith("envelope: ") and not r.envelope.contained and r.envelope.margin < 0
    assert r.envelope.n_infeasible <= 256 and r.envelope.n_points == 256
    heave = r.duty_cycles[0]
    assert heave.exceeded == ["force_max", "speed_max", "power_max"] and not heave.within_limits
    assert sum(s.startswith("duty cycle 'heave'") for s in r.reasons) == 3
    assert any(s.startswith("duty cycle 'paper'") for s in r.reasons)
    d = r.to_dict()
    assert d["meets_spec"] is False and d["envelope"]["contained"] is False and len(d["duty_cycles"]) == 2


def test_an_empty_spec_and_a_met_spec():
    assert check_design(M, Spec()).to_dict() == {"meets_spec": True, "reasons": [], "envelope": None,
                                                 "duty_cycles": []}
    spec = Spec(envelope=Envelope(CENTRE, [0.05, 0.05, 0.05, 0.05]),
                duty_cycles=(DutyCycle("heave", sine("h", 0.05, 0.5)),),
                limits=Limits(force_max=2000.0, speed_max=0.5, power_max=500.0))
    r = check_design(M, spec)
    assert r.meets_spec and r.reasons == [] and r.envelope.contained and r.duty_cycles[0].within_limits


def test_a_heavier_cabin_needs_more_force():
    spec = Spec(duty_cycles=(DutyCycle("heave", sine("h", 0.05, 0.5)),))
    light = check_design(M, spec).duty_cycles[0]
    heavy = check_design(M.with_params(m_sc=2 * M.m_sc), spec).duty_cycles[0]
    assert np.all(heavy.force_peak > 1.3 * light.force_peak)
    assert_close(heavy.speed_peak, light.speed_peak, rtol=1e-14)  # kinematics do not depend on the payload


# ---- the spec's own checks ----------------------------------------------------------------------------
FULL = {"envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.1, 0.05, 0.05, 0.1], "n": 5},
        "duty_cycles": [{"name": "paper", "trajectory": {"kind": "paper"}, "n_samples": 401},
                        {"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.05,
                                                         "frequency": 0.5, "centre": [1.95, 0, 0, 0.7854],
                                                         "duration": 4.0}, "n_samples": 401}],
        "limits": {"force_max": 2000.0, "speed_max": 0.5, "power_max": 500.0}}


def test_spec_round_trips():
    s = Spec.from_dict(FULL)
    assert s.to_dict() == FULL and Spec.from_dict(s.to_dict()) == s
    assert Spec.from_dict({}) == Spec() == Spec.from_dict(None)
    assert Spec.from_dict({"limits": {"force_max": 10}}).limits == Limits(force_max=10.0)
    assert Envelope(CENTRE, [0, 0, 0, 0], n=2).points().shape == (16, 4)
    pts = Envelope([2.0, 0.1, 0.0, 0.5], [0.1, 0.0, 0.2, 0.3], n=3).points()
    assert pts.shape == (81, 4) and pts.min(axis=0).tolist() == pytest.approx([1.9, 0.1, -0.2, 0.2])
    assert pts.max(axis=0).tolist() == pytest.approx([2.1, 0.1, 0.2, 0.8])


def _with(path, value):
    import copy
    d = copy.deepcopy(FULL)
    node = d
    for k in path[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@pytest.mark.parametrize("path, value, message", [
    (("envelope", "half_widths", 2), -0.1, r"spec\.envelope\.half_widths\[2\]: must be >= 0"),
    (("envelope", "half_widths", 0), 2.0, r"spec\.envelope\.half_widths\[0\]: the lowest heave"),
    (("envelope", "half_widths", 2), 1.6, r"spec\.envelope\.half_widths\[2\]: \|phi_y\|"),
    (("envelope", "centre", 3), float("nan"), r"spec\.envelope\.centre\[3\]: must be finite"),
    (("envelope", "centre"), [1.9, 0.0], r"spec\.envelope\.centre: must be 4 numbers"),
    (("envelope", "n"), ENVELOPE_N_MAX + 1, r"spec\.envelope\.n: must be in \[2, 15\]"),
    (("envelope", "n"), 1, r"spec\.envelope\.n:"),
    (("envelope", "n"), 5.5, r"spec\.envelope\.n: must be an integer"),
    (("envelope", "n"), True, r"spec\.envelope\.n: must be an integer"),
    (("envelope", "size"), 1, r"spec\.envelope: unknown field\(s\) \['size'\]"),
    (("envelope", "centre"), KeyError, r"spec\.envelope\.centre: required"),
    (("limits", "force_max"), -1.0, r"spec\.limits\.force_max: must be > 0 N"),
    (("limits", "speed_max"), float("inf"), r"spec\.limits\.speed_max: must be finite"),
    (("limits", "power"), 1.0, r"spec\.limits: unknown field"),
    (("duty_cycles", 1, "trajectory", "axis"), "x", r"spec\.duty_cycles\[1\]\.trajectory\.axis:"),
    (("duty_cycles", 1, "trajectory", "frequency"), -1.0, r"spec\.duty_cycles\[1\]\.trajectory\.frequency: must be > 0"),
    (("duty_cycles", 1, "trajectory", "duration"), KeyError, r"spec\.duty_cycles\[1\]\.trajectory\.duration: required"),
    (("duty_cycles", 1, "trajectory", "kind"), "square", r"spec\.duty_cycles\[1\]\.trajectory\.kind:"),
    (("duty_cycles", 0, "trajectory", "t"), [0, 1], r"spec\.duty_cycles\[0\]\.trajectory: unknown field"),
    (("duty_cycles", 0, "n_samples"), 1, r"spec\.duty_cycles\[0\]\.n_samples: must be in"),
    (("duty_cycles", 0, "n_samples"), tr.MAX_SAMPLES + 1, r"spec\.duty_cycles\[0\]\.n_samples: must be in"),
    (("duty_cycles", 0, "name"), "", r"spec\.duty_cycles\[0\]\.name: must be a non-empty string"),
    (("duty_cycles", 1, "name"), "paper", r"spec\.duty_cycles\[1\]\.name: 'paper' is used twice"),
    (("duty_cycles", 0, "speed"), 1, r"spec\.duty_cycles\[0\]: unknown field"),
    (("duty_cycles",), {"name": "x"}, r"spec\.duty_cycles: must be a list"),
    (("extra",), 1, r"spec: unknown field\(s\) \['extra'\]"),
])
def test_bad_input_names_the_field(path, value, message):
    with pytest.raises(ValueError, match="^" + message):
        Spec.from_dict(_with(path, value))


def test_bad_samples_name_the_field():
    bad = {"duty_cycles": [{"name": "s", "trajectory": {"kind": "samples", "t": [0, 1, 1, 2],
                                                        "q": [[1.9, 0, 0, 0]] * 4}}]}
    with pytest.raises(ValueError, match=r"^spec\.duty_cycles\[0\]\.trajectory\.t: times must be strictly increasing"):
        Spec.from_dict(bad)
    bad["duty_cycles"][0]["trajectory"] = {"kind": "samples", "t": [0, 1, 2, 3], "q": [[1.9, 0, 0, 0]] * 3}
    with pytest.raises(ValueError, match=r"^spec\.duty_cycles\[0\]\.trajectory\.q: "):
        Spec.from_dict(bad)
