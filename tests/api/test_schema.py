"""Property-based: schemathesis drives every operation of the OpenAPI document in-process with **every check**
(no 5xx, responses match the document, schema-invalid requests are rejected, and schema-valid requests are
accepted: ``positive_data_acceptance``). The app's own document states its configurable limits
(``rpsp_api.main._limits_into_document``), so the small caps below are part of the schema schemathesis reads.

Rules a JSON Schema cannot state (all are in the fields' descriptions) are adapted in the generated data,
and only those: the sample times of a ``samples`` trajectory are made strictly increasing, t and q cut to one
length, a spline that leaves h > 0 or |phi_y| < π/2 between the samples replaced by a constant pose, and
parameter overrides that break one of the core's *pair* rules (s_min < s_max, a positive-
definite inertia, ...: the ``Params`` description lists them) are dropped, using the core's own check.
Everything else schemathesis generates is sent as generated."""

from __future__ import annotations

import schemathesis
from hypothesis import HealthCheck, settings
from rpsp_api.main import create_app

from .conftest import make_settings

# every request schemathesis makes is cheap: only `coarse` (12×16) fits under the grid caps, so the default
# resolution is `coarse` here (the document says so); population × (iterations + 1) <= 8 for every allowed pair
app = create_app(make_settings(max_jobs_per_client=100_000, max_n_h=12, max_n_phi=16, max_population=4,
                               max_iterations=1, max_evaluations=8, max_sweep_designs=1, max_batch_designs=2,
                               max_forward_wall_s=2.0, max_trajectory_samples=100))
schema = schemathesis.openapi.from_asgi("/openapi.json", app)


def _designs(body):
    if not isinstance(body, dict):
        return []
    out = [body["design"]] if isinstance(body.get("design"), dict) else []
    out += [d for d in body.get("designs") or [] if isinstance(d, dict)]
    if body.get("kind") in ("optimize", "sweep", "sample"):
        out.append(body)  # a job's preset/params
    return out


#: the core's pair rules: the parameter a message names -> the overrides that rule involves
PAIRS = {"s_min": {"s_min", "s_max"}, "s_max": {"s_min", "s_max"}, "b_min": {"b_min", "b_max"},
         "b_max": {"b_min", "b_max"}, "a_min": {"a_min", "a_max"}, "a_max": {"a_min", "a_max"},
         "a": {"a_min", "a_max"}, "l_cyl/l_pis": {"l_cyl", "l_pis", "s_max"}}


def _drop_bad_pairs(d: dict) -> None:
    from rpsp.model import make_model
    from rpsp_services.specs import field_of

    params = d.get("params")
    while isinstance(params, dict) and params:
        try:
            make_model(d.get("a"), d.get("alpha"), preset=d.get("preset") or "default", params=params)
            return
        except ValueError as exc:
            name = field_of(exc)
            group = PAIRS.get(name, {name} | set(name.split("/")))
            if not group & set(params):
                return  # not a rule about these overrides: send it as generated
            for n in group:
                params.pop(n, None)


def _bounds_in_the_box(body: dict) -> None:
    """A job's ``bounds`` pairs must be ordered (lo < hi) and lie in the design box, whose a range the job's
    preset/params set: unstatable in the schema. Each pair is sorted and clipped into the box; one that
    collapses becomes the box's own range."""
    import math

    from rpsp_services.job_specs import base_design
    from rpsp_services.specs import build_model

    bounds = body.get("bounds")
    if not isinstance(bounds, dict):
        return
    try:
        model = build_model(base_design(body))
    except Exception:  # the design's own parameters are rejected: that is the 422 the case tests
        return
    box = {"a": (float(model.a_min), float(model.a_max)), "alpha": (0.0, math.pi / 2)}
    for name, (b_lo, b_hi) in box.items():
        v = bounds.get(name)
        if not (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v)):
            continue
        lo, hi = (min(max(float(x), b_lo), b_hi) for x in sorted(v))
        bounds[name] = [lo, hi] if lo < hi else [b_lo, b_hi]


def _unstatable_rules(body):
    for d in _designs(body):
        _drop_bad_pairs(d)
    if isinstance(body, dict) and body.get("kind") in ("optimize", "sweep", "sample"):
        _bounds_in_the_box(body)
    if isinstance(body, dict) and body.get("kind") in ("optimize", "sample"):
        _objective_parts(body)
        _n_variable_rules(body)
    if isinstance(body, dict) and isinstance(body.get("spec"), dict):
        _spec_rules(body["spec"])
    _samples_rules(body.get("trajectory") if isinstance(body, dict) else None, body)
    return body


#: what an objective that needs a part of the spec gets when the spec lacks it (small, so the job stays cheap)
SPEC_PARTS = {"duty_cycles": [{"name": "heave", "n_samples": 21, "trajectory": {
                  "kind": "sine", "axis": "h", "amplitude": 0.02, "frequency": 1.0,
                  "centre": [1.95, 0.0, 0.0, 0.7854], "duration": 1.0}}],
              "envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.05, 0.03, 0.03, 0.05], "n": 2}}


def _objective_parts(body: dict) -> None:
    """An N-variable job's objectives need parts of its spec (the ``spec`` field's description: force_peak and
    power_peak need duty_cycles, margin an envelope; else 422 at objectives[i]): a spec that lacks the part an
    objective needs is given a small one (:data:`SPEC_PARTS`), so those objectives are exercised, not dropped."""
    import copy

    from rpsp.design_space import OBJECTIVES

    objectives = body.get("objectives")
    if not isinstance(objectives, list):
        return
    needs = {OBJECTIVES[o].needs for o in objectives if isinstance(o, str) and o in OBJECTIVES}
    for part in ("duty_cycles", "envelope"):
        if part in needs:
            if not isinstance(body.get("spec"), dict):
                body["spec"] = {}
            if not body["spec"].get(part):
                body["spec"][part] = copy.deepcopy(SPEC_PARTS[part])


def _n_variable_rules(body: dict) -> None:
    """An N-variable job: each variable's pair sorted and clipped into its physical range (the base design's
    a range, ...; one that collapses becomes a small range inside it), objectives listed once and only those
    the spec has the parts for (else the paper's two), hv_ref one value per objective (else left out)."""
    import math

    from rpsp.design_space import OBJECTIVES, variable_limits
    from rpsp_services.job_specs import base_design
    from rpsp_services.specs import build_model

    try:
        model = build_model(base_design(body))
    except Exception:  # the design's own parameters are rejected: that is the 422 the case tests
        return
    variables = body.get("variables")
    if isinstance(variables, dict):
        for name, v in list(variables.items()):
            if not (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v)):
                continue
            try:
                p_lo, p_hi, open_lo = variable_limits(name, model)
            except KeyError:
                continue
            p_lo = max(p_lo, -1e6) + (1e-6 if open_lo else 0.0)
            p_hi = min(p_hi, 1e6)
            lo, hi = (min(max(float(x), p_lo), p_hi) for x in sorted(v))
            variables[name] = [lo, hi] if lo < hi else [p_lo, min(p_hi, p_lo + 1.0) if math.isfinite(p_lo) else p_hi]
    spec = body.get("spec") if isinstance(body.get("spec"), dict) else {}
    objectives = body.get("objectives")
    if isinstance(objectives, list):
        have = {"envelope": spec.get("envelope") is not None, "duty_cycles": bool(spec.get("duty_cycles")),
                "evaluation": True, "params": True}
        kept = [o for i, o in enumerate(objectives) if o in OBJECTIVES and o not in objectives[:i]
                and have[OBJECTIVES[o].needs]]
        body["objectives"] = kept if len(kept) >= 2 else ["inv_volume", "gamma_pt"]
    k = len(body.get("objectives") or ["inv_volume", "gamma_pt"])
    if isinstance(body.get("hv_ref"), list) and len(body["hv_ref"]) != k:
        body.pop("hv_ref")


def _spec_rules(spec: dict) -> None:
    """A design check's spec (POST /designs/check): the envelope's lowest heave > 0 and |phi_y| < π/2 over it,
    a sine's heave > 0 and |phi_y| < π/2 over its swing (halved into range), duty-cycle names unique, and each
    ``samples`` trajectory adapted as the top-level one."""
    from rpsp.kinematics import PHI_Y_LIMIT

    env = spec.get("envelope")
    if isinstance(env, dict) and isinstance(env.get("centre"), list) and isinstance(env.get("half_widths"), list):
        c, w = env["centre"], env["half_widths"]
        if len(c) == 4 and len(w) == 4 and all(isinstance(x, (int, float)) for x in c + w):
            if c[0] - w[0] <= 0:
                w[0] = c[0] / 2
            if abs(c[2]) + w[2] >= PHI_Y_LIMIT:
                w[2] = (PHI_Y_LIMIT - abs(c[2])) / 2
    cycles = spec.get("duty_cycles")
    for i, cyc in enumerate(cycles if isinstance(cycles, list) else []):
        if not isinstance(cyc, dict):
            continue
        if isinstance(cyc.get("name"), str):
            cyc["name"] = f"{i}:{cyc['name']}"[:100]
        traj = cyc.get("trajectory")
        if isinstance(traj, dict) and traj.get("kind") == "sine":
            c, amp = traj.get("centre"), traj.get("amplitude")
            if isinstance(c, list) and len(c) == 4 and isinstance(amp, (int, float)):
                if traj.get("axis") == "h" and c[0] - amp <= 0:
                    traj["amplitude"] = c[0] / 2
                if traj.get("axis") == "phi_y" and abs(c[2]) + amp >= PHI_Y_LIMIT:
                    traj["amplitude"] = (PHI_Y_LIMIT - abs(c[2])) / 2
        _samples_rules(traj, cyc)


def _samples_rules(traj, body) -> None:
    if isinstance(traj, dict) and traj.get("kind") == "samples" and isinstance(traj.get("t"), list):
        t = traj["t"]
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in t):
            traj["t"] = [float(i) + 1e-3 * (float(x) % 1.0) for i, x in enumerate(sorted(t))]
        q = traj.get("q")
        if isinstance(q, list) and len(q) != len(traj["t"]) and min(len(q), len(traj["t"])) >= 4:
            n = min(len(q), len(traj["t"]))  # t and q of one length
            traj["t"], traj["q"] = traj["t"][:n], q[:n]
        _interpolant_in_range(traj, body)


def _interpolant_in_range(traj: dict, body: dict) -> None:
    """The spline through the samples must stay at h > 0 and |phi_y| < π/2 *between* them too (the samples
    themselves are bounded by the schema); when it does not, the poses are made one constant pose."""
    import numpy as np
    from rpsp.kinematics import PHI_Y_LIMIT
    from rpsp.trajectory import spline_trajectory

    try:
        t = np.asarray(traj["t"], dtype=float)
        tr = spline_trajectory(t, traj["q"])
        n = int(body.get("n_samples") or 201)
        q = np.asarray(tr.evaluate(np.linspace(t[0], t[-1], max(n, 4 * len(t))))[0])
        ok = bool(np.all(q[:, 0] > 0) and np.all(np.abs(q[:, 2]) < PHI_Y_LIMIT))
    except (ValueError, TypeError, IndexError):
        ok = False
    if not ok and isinstance(traj.get("q"), list) and traj["q"]:
        traj["q"] = [list(traj["q"][0])] * len(traj["q"])


def _positive(case) -> bool:
    """Is this a positive (schema-valid) case? Only those are adapted: a negative case stays invalid."""
    meta = getattr(case, "_meta", None)
    mode = getattr(getattr(meta, "generation", None), "mode", None)
    return str(getattr(mode, "value", mode)) == "positive"


@schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
def test_api_conforms(case):
    if _positive(case) and isinstance(case.body, dict):  # every phase (examples, coverage, fuzzing)
        case.body = _unstatable_rules(case.body)
    case.call_and_validate(timeout=30)


def test_the_document_states_the_limits():
    doc = app.openapi()
    s = doc["components"]["schemas"]
    assert s["ResolutionGrid"]["properties"]["n_h"]["maximum"] == 12
    assert s["InverseKinematicsRequest"]["properties"]["poses"]["maxItems"] == 500
    assert s["OptimizeJob"]["properties"]["population"]["maximum"] == 4
    res = s["EvaluateRequest"]["properties"]["resolution"]
    assert res["anyOf"][0]["enum"] == ["coarse"] and res["default"] == "coarse"


def teardown_module(module):
    app.state.services.close()
