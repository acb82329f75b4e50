"""POST /api/v1/designs/check (issue 14): the sizing equals /dynamics/inverse's numbers for the same trajectory
and n_samples, every answer matches the committed document, the cache serves a repeat, the payload goes in the
design's params, an impossible spec is an answer (200, meets_spec false, reasons) and bad input is a 422 naming
the field."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema_rs
import numpy as np
import pytest

DOC = json.loads((Path(__file__).resolve().parents[2] / "openapi" / "openapi.json").read_text())
URL = "/api/v1/designs/check"
D = {"a": 0.83, "alpha": 0.46, "preset": "default"}
CENTRE = [1.95, 0.0, 0.0, 0.7854]


def _validate(body: dict, status: int = 200) -> None:
    op = DOC["paths"][URL]["post"]
    schema = op["responses"][str(status)]["content"]["application/json"]["schema"]
    v = jsonschema_rs.validator_for({**schema, "components": DOC["components"]})
    errors = [f"{e.instance_path}: {e.message}" for e in v.iter_errors(body)]
    assert not errors, errors[:5]


def _check(client, design, spec, status=200):
    r = client.post(URL, json={"design": design, "spec": spec})
    assert r.status_code == status, r.text[:800]
    _validate(r.json(), status)
    return r.json()


def _arr(x):
    return np.array([[np.nan if v is None else v for v in row] for row in x], dtype=float) \
        if x and isinstance(x[0], list) else np.array([np.nan if v is None else v for v in x], dtype=float)


@pytest.mark.parametrize("design, traj", [
    ({"a": 0.96, "alpha": 0.69}, {"kind": "paper"}),  # crosses a type-II singularity at t ≈ 0.5594 s
    (D, {"kind": "samples", "t": [0.0, 0.5, 1.0, 1.5, 2.0, 2.5],
         "q": [[1.95, 0.02 * k, -0.01 * k, 0.785 + 0.03 * k] for k in range(6)]}),
])
def test_sizing_is_the_inverse_dynamics_endpoint(client, design, traj):
    n = 400
    dyn = client.post("/api/v1/dynamics/inverse", json={"design": design, "trajectory": traj, "n_samples": n})
    assert dyn.status_code == 200, dyn.text[:500]
    dyn = dyn.json()
    chk = _check(client, design, {"duty_cycles": [{"name": "c", "trajectory": traj, "n_samples": n}]})
    c = chk["duty_cycles"][0]
    F, P, sd = _arr(dyn["forces"]), _arr(dyn["powers"]), _arr(dyn["stroke_rates"])
    ok = ~np.array(dyn["near_singular"])
    assert c["force_peak"] == np.abs(F[ok]).max(axis=0).tolist()
    assert c["force_rms"] == np.sqrt(np.mean(F[ok] ** 2, axis=0)).tolist()
    assert c["speed_peak"] == np.abs(sd).max(axis=0).tolist()
    assert c["leg_power_peak"] == np.abs(P[ok]).max(axis=0).tolist()
    assert max(c["force_peak"]) == dyn["force_max_abs"]
    assert (c["power_peak"], c["power_min"]) == (dyn["power_max"], dyn["power_min"])
    p, t = _arr(dyn["power_total"]), _arr(dyn["t"])
    assert c["energy"] == float(np.trapezoid(p, t))
    assert c["energy_positive"] == float(np.trapezoid(np.maximum(p, 0.0), t))
    assert c["kci_min"] == min(dyn["kci"]) and c["singular_times"] == dyn["singular_times"]
    assert c["singular_intervals"] == dyn["singular_intervals"] and c["violations"] == dyn["violations"]
    assert c["n_samples"] == len(dyn["t"]) == n and c["duration"] == dyn["t"][-1] - dyn["t"][0]
    assert c["n_near_singular"] == int((~ok).sum())
    if traj["kind"] == "paper":
        assert len(c["singular_times"]) == 1 and not chk["meets_spec"]
        assert any("singularity" in s for s in chk["reasons"])


def test_a_met_spec_then_the_cache(client):
    spec = {"envelope": {"centre": CENTRE, "half_widths": [0.05, 0.03, 0.03, 0.05], "n": 4},
            "duty_cycles": [{"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.05,
                                                             "frequency": 0.5, "centre": CENTRE, "duration": 4.0},
                             "n_samples": 201}],
            "limits": {"force_max": 2000.0, "speed_max": 0.5, "power_max": 500.0}}
    first = _check(client, {**D, "params": {"m_sc": 14.5}}, spec)
    assert first["meets_spec"] is True and first["reasons"] == [] and first["cached"] is False
    env = first["envelope"]
    assert env["contained"] and env["n_points"] == 256 and env["n_infeasible"] == 0 and env["margin"] > 0
    assert first["duty_cycles"][0]["within_limits"] and first["duty_cycles"][0]["exceeded"] == []
    again = _check(client, {**D, "params": {"m_sc": 14.5}}, spec)
    assert again["cached"] is True and again["key"] == first["key"]
    strip = ("cached", "wall_s")
    assert {k: v for k, v in again.items() if k not in strip} == {k: v for k, v in first.items() if k not in strip}


def test_the_payload_is_the_designs_params(client):
    spec = {"duty_cycles": [{"name": "roll", "trajectory": {"kind": "sine", "axis": "phi_x", "amplitude": 0.05,
                                                            "frequency": 1.0, "centre": CENTRE, "duration": 2.0},
                             "n_samples": 101}]}
    light = _check(client, D, spec)
    heavy = _check(client, {**D, "params": {"m_sc": 28.0, "I_sc": [21.64, 14.66, 17.08], "d_sc": [0.0, 0.0, 1.3]}},
                   spec)
    assert light["key"] != heavy["key"]
    lf, hf = np.array(light["duty_cycles"][0]["force_peak"]), np.array(heavy["duty_cycles"][0]["force_peak"])
    assert np.all(hf > 1.3 * lf)
    assert light["duty_cycles"][0]["speed_peak"] == heavy["duty_cycles"][0]["speed_peak"]


def test_an_impossible_spec_is_an_answer(client):
    spec = {"envelope": {"centre": CENTRE, "half_widths": [0.4, 0.5, 0.5, 1.0], "n": 3},
            "duty_cycles": [{"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.05,
                                                             "frequency": 0.5, "centre": CENTRE, "duration": 4.0},
                             "n_samples": 101}],
            "limits": {"force_max": 1.0, "speed_max": 1e-6}}
    r = _check(client, D, spec)
    assert r["meets_spec"] is False and r["envelope"]["contained"] is False and r["envelope"]["margin"] < 0
    assert r["reasons"][0].startswith("envelope: ")
    assert r["duty_cycles"][0]["exceeded"] == ["force_max", "speed_max"]
    assert len(r["reasons"]) == 3


def test_an_empty_spec(client):
    r = _check(client, D, {})
    assert (r["meets_spec"], r["reasons"], r["envelope"], r["duty_cycles"]) == (True, [], None, [])
    r = client.post(URL, json={"design": D})
    assert r.status_code == 200 and r.json()["meets_spec"] is True


def test_a_left_out_n_samples_is_capped_at_the_server_limit(client):
    r = _check(client, D, {"duty_cycles": [{"name": "p", "trajectory": {"kind": "paper"}}]})
    assert r["duty_cycles"][0]["n_samples"] == 400  # 401 by default, the test server's limit is 400


SINE = {"kind": "sine", "axis": "h", "amplitude": 0.05, "frequency": 0.5, "centre": CENTRE, "duration": 4.0}


@pytest.mark.parametrize("spec, loc", [
    ({"envelope": {"centre": CENTRE, "half_widths": [0.1, 0.05, -0.05, 0.1]}}, ["spec", "envelope", "half_widths", 2]),
    ({"envelope": {"centre": CENTRE, "half_widths": [0.1, 0.05, 0.05, 0.1], "n": 1000}}, ["spec", "envelope", "n"]),
    ({"envelope": {"centre": CENTRE, "half_widths": [2.0, 0.05, 0.05, 0.1]}}, ["spec", "envelope", "half_widths", 0]),
    ({"envelope": {"centre": [1.95, 0, 1.5, 0], "half_widths": [0.1, 0.05, 0.1, 0.1]}},
     ["spec", "envelope", "half_widths", 2]),
    ({"envelope": {"centre": CENTRE, "half_widths": [0.1, 0.05, 0.05]}}, ["spec", "envelope", "half_widths", 3]),
    ({"envelope": {"half_widths": [0.1, 0.05, 0.05, 0.1]}}, ["spec", "envelope", "centre"]),
    ({"limits": {"force_max": -1.0}}, ["spec", "limits", "force_max"]),
    ({"limits": {"torque_max": 1.0}}, ["spec", "limits", "torque_max"]),
    ({"extra": 1}, ["spec", "extra"]),
    ({"duty_cycles": [{"name": "s", "trajectory": {**SINE, "axis": "x"}}]},
     ["spec", "duty_cycles", 0, "trajectory", "sine", "axis"]),
    ({"duty_cycles": [{"name": "s", "trajectory": {**SINE, "amplitude": 3.0}}]},
     ["spec", "duty_cycles", 0, "trajectory", "amplitude"]),
    ({"duty_cycles": [{"name": "s", "trajectory": {**SINE, "frequency": 0}}]},
     ["spec", "duty_cycles", 0, "trajectory", "sine", "frequency"]),
    ({"duty_cycles": [{"name": "s", "trajectory": SINE, "n_samples": 5000}]}, ["spec", "duty_cycles", 0, "n_samples"]),
    ({"duty_cycles": [{"name": "s", "trajectory": SINE}, {"name": "s", "trajectory": {"kind": "paper"}}]},
     ["spec", "duty_cycles", 1, "name"]),
    ({"duty_cycles": [{"name": "", "trajectory": SINE}]}, ["spec", "duty_cycles", 0, "name"]),
    ({"duty_cycles": [{"name": "s", "trajectory": {"kind": "samples", "t": list(range(401)),
                                                   "q": [CENTRE] * 401}}]},
     ["spec", "duty_cycles", 0, "trajectory", "t"]),
])
def test_bad_input_is_a_422_naming_the_field(client, spec, loc):
    r = client.post(URL, json={"design": D, "spec": spec})
    assert r.status_code == 422, r.text[:500]
    locs = [d["loc"] for d in r.json()["detail"]]
    assert ["body"] + loc in locs, locs


@pytest.mark.parametrize("raw, loc", [
    (b'{"design": {"a": 0.83, "alpha": 0.46}, "spec": {"limits": {"force_max": NaN}}}', ["spec", "limits", "force_max"]),
    (b'{"design": {"a": 0.83, "alpha": 0.46}, "spec": {"envelope": {"centre": [1.95, 0, 0, Infinity], '
     b'"half_widths": [0.1, 0, 0, 0]}}}', ["spec", "envelope", "centre", 3]),
])
def test_nan_and_inf_are_422(client, raw, loc):
    r = client.post(URL, content=raw, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text[:500]
    assert ["body"] + loc in [d["loc"] for d in r.json()["detail"]]


def test_a_bad_design_is_a_422_naming_it(client):
    r = client.post(URL, json={"design": {"a": 0.83, "alpha": 0.46, "params": {"s_min": 2.5}}, "spec": {}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "design", "params", "s_min"]


def test_the_document_states_the_sample_cap():
    s = DOC["components"]["schemas"]
    assert s["DutyCycle"]["properties"]["n_samples"]["maximum"] == 20_000  # the default max_trajectory_samples
    assert s["Envelope"]["properties"]["n"]["maximum"] == 15
    assert math.isclose(s["Envelope"]["properties"]["centre"]["prefixItems"][0]["minimum"], 0.01)
