"""Unit tests of the Spec tab's pieces (no browser, no server): the design space read from the API's OpenAPI
document, the presets, the spec's fields, the ``POST /jobs`` body of an N-variable job, a front row's design,
the text of a check's answer, the parallel coordinates, the 3-objective scene front, the envelope box, the
client's new calls and the session state's parameters of an N-variable design."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import httpx
import numpy as np
import pytest

from rpsp_explorer import specdata
from rpsp_explorer.client import ApiClient
from rpsp_explorer.drawing import WORKSPACE_ORIGIN
from rpsp_explorer.front3 import (ENVELOPE_BAD, ENVELOPE_OK, ENVELOPE_UNCHECKED, FRONT3_ORIGIN, FRONT3_ROTATION,
                                  FRONT3_SIZE, Axis, EnvelopeBox, FrontPlot3Obj, box_edges)
from rpsp_explorer.state import SessionState, variable_params

ROOT = Path(__file__).resolve().parents[2]
OPENAPI = json.loads((ROOT / "openapi" / "openapi.json").read_text())


# ---- the design space ------------------------------------------------------------------------------------
def test_design_space_comes_from_the_openapi_document():
    params = {"parameters": {"a": {"unit": "m"}, "alpha": {"unit": "rad"}, "s_max": {"unit": "m"},
                             "m_sc": {"unit": "kg"}},
              "presets": {"default": {"a_min": 0.45, "a_max": 1.5, "s_max": 2.2, "m_sc": 14.0, "kci_min": 0.05,
                                      "gamma_max": 1.4}}}
    sp = specdata.design_space(OPENAPI, params)
    assert sp.variables[:3] == ["a", "alpha", "l_pl"] and "s_max" in sp.variables
    assert "a_min" not in sp.variables and "d_sc" not in sp.variables  # not scalar design variables
    assert [o.name for o in sp.objectives] == ["inv_volume", "gamma_pt", "force_peak", "power_peak",
                                                "stroke_range", "margin"]
    units = {o.name: o.unit for o in sp.objectives}
    assert units == {"inv_volume": "1/(m·rad³)", "gamma_pt": "W", "force_peak": "N", "power_peak": "W",
                     "stroke_range": "m", "margin": "1"}
    assert sp.objective("margin").direction == "max" and sp.objective("force_peak").direction == "min"
    assert sp.objective("margin").description.startswith("the envelope's margin")
    assert "Default" not in sp.objective("margin").description
    assert sp.algorithms == ["mogeo", "mopso", "nsga2", "nsga3"]
    assert sp.max_population == 500
    assert sp.unit("s_max") == "m" and sp.unit("force_peak") == "N" and sp.unit("nothing") == ""
    # suggested bounds (inputs): a over [a_min, a_max], others ± 20 % of the preset's value
    assert specdata.default_bounds("a", sp) == [0.45, 1.5]
    assert specdata.default_bounds("s_max", sp) == [1.76, 2.64]
    assert specdata.default_bounds("m_sc", sp) == [11.2, 16.8]
    assert specdata.default_bounds("kci_min", sp) == [0.0, 0.1]
    assert specdata.default_bounds("gamma_max", sp) == [1.12, 1.5707]


def test_design_space_without_n_variable_jobs_is_an_error():
    with pytest.raises(ValueError, match="no OptimizeJob"):
        specdata.design_space({"components": {"schemas": {}}})


# ---- the spec ----------------------------------------------------------------------------------------------
def test_presets_hold_the_readme_example_and_are_copies():
    p = specdata.preset(specdata.DEFAULT_PRESET)
    assert p.params == {"m_sc": 28.0}
    assert p.spec["envelope"]["half_widths"] == [0.1, 0.08, 0.08, 0.15]
    assert [c["name"] for c in p.spec["duty_cycles"]] == ["heave", "roll"]
    assert p.spec["limits"] == {"force_max": 250.0, "speed_max": 0.6, "power_max": 60.0}
    assert set(p.variables) == {"a", "alpha", "s_min", "s_max"}
    assert p.objectives == ("stroke_range", "force_peak", "margin")
    p.spec["envelope"]["n"] = 9
    assert specdata.preset(specdata.DEFAULT_PRESET).spec["envelope"]["n"] == 5  # the preset is not edited


def test_fields_replace_the_envelope_and_limits_of_the_spec():
    spec = specdata.preset(specdata.DEFAULT_PRESET).spec
    out = specdata.with_fields(spec, ([2.0, 0, 0, 0.7], [0.1, 0.2, 0.3, 0.4], 3),
                               {"force_max": 100.0, "speed_max": 0.0, "power_max": None})
    assert out["envelope"] == {"centre": [2.0, 0.0, 0.0, 0.7], "half_widths": [0.1, 0.2, 0.3, 0.4], "n": 3}
    assert out["limits"] == {"force_max": 100.0}  # 0 and None: not limited
    assert out["duty_cycles"] == spec["duty_cycles"]
    out = specdata.with_fields(spec, None, {"force_max": 0.0})
    assert "envelope" not in out and "limits" not in out
    assert "envelope" in spec  # the input is untouched


def test_bad_json_is_a_readable_value_error():
    with pytest.raises(ValueError, match=r"Spec \(JSON\) is not valid JSON: .* line 1"):
        specdata.parse_spec('{"envelope": ')
    with pytest.raises(ValueError, match="must be an object"):
        specdata.parse_spec("[1, 2]")
    assert specdata.parse_spec("  ") == {}
    assert json.loads(specdata.dumps(specdata.README_SPEC)) == specdata.README_SPEC


def test_a_checked_design_takes_the_payload_under_its_own_parameters():
    assert specdata.merged_params({"m_sc": 28.0}, {"s_max": 2.3, "m_sc": 20.0}) == {"m_sc": 20.0, "s_max": 2.3}
    assert specdata.merged_params({}, None) is None


# ---- a check's answer as text ------------------------------------------------------------------------------
CHECK = {
    "meets_spec": False, "reasons": ["envelope: 36 of 625 points are outside the workspace (margin -0.08656; "
                                     "worst [1.85, -0.08, 0.08, 0.9354] violates stroke_min)"],
    "envelope": {"contained": False, "n_points": 625, "n_infeasible": 36, "margin": -0.0865559345547939,
                 "worst_pose": [1.85, -0.08, 0.08, 0.9354], "worst_constraints": ["stroke_min"],
                 "binding_constraint": "stroke_min", "violations": {"stroke_min": 36}},
    "duty_cycles": [{"name": "roll", "n_samples": 201, "duration": 2.0, "force_peak": [143.04, 143.05, 143.04, 143.05],
                     "force_rms": [104.87, 104.88, 104.87, 104.88], "speed_peak": [0.12, 0.12, 0.12, 0.12],
                     "leg_power_peak": [12.1, 12.2, 12.1, None], "power_peak": 30.5, "power_min": -30.5,
                     "energy": 1.5e-16, "energy_positive": 11.16, "kci_min": 0.13, "singular_times": [0.5594],
                     "singular_intervals": [], "n_near_singular": 2, "violations": {"stroke_min": [[0.0, 6.28]]},
                     "within_limits": False, "exceeded": ["force_max"], "meets_spec": False,
                     "reasons": ["duty cycle 'roll': peak |F_i| = 143.05 N (leg 2) exceeds force_max = 100 N"]}],
    "cached": False, "key": "k", "wall_s": 0.031}


def test_verdict_names_the_violation_and_the_margin():
    text = specdata.verdict_markdown(CHECK)
    assert "**meets_spec: false**" in text
    assert CHECK["reasons"][0] in text
    assert "**NOT contained** — 36 of 625 check points infeasible; **margin -0.0866**" in text
    assert "binding stroke_min at [1.8500, -0.0800, 0.0800, 0.9354]" in text
    assert "violations (points): stroke_min 36" in text
    ok = specdata.verdict_markdown({**CHECK, "meets_spec": True, "reasons": [], "envelope": None})
    assert "**meets_spec: true**" in ok and "No envelope" in ok


def test_sizing_table_per_duty_cycle_and_leg():
    text = specdata.sizing_markdown(CHECK)
    assert "**Duty cycle `roll`** (201 samples over 2.000 s): exceeds force_max; does NOT meet the spec" in text
    assert "| force peak (N) | 143.04 | 143.05 | 143.04 | 143.05 |" in text
    assert "| force RMS (N) | 104.87 | 104.88 | 104.87 | 104.88 |" in text
    assert "| speed peak (m/s) | 0.1200 | 0.1200 | 0.1200 | 0.1200 |" in text
    assert "| power peak (W) | 12.10 | 12.20 | 12.10 | — |" in text  # a missing value is a dash
    assert "energy per cycle: net 1.500e-16 J, positive part 11.160 J" in text
    assert "singular instants: 0.5594 s" in text and "near-singular samples: 2" in text
    assert "stroke_min over 0.00–6.28 s" in text
    assert CHECK["duty_cycles"][0]["reasons"][0] in text
    assert "No duty cycle" in specdata.sizing_markdown({"duty_cycles": []})


# ---- N-variable jobs ------------------------------------------------------------------------------------
def test_job_bodies_of_an_optimiser_and_of_a_sample():
    spec = {"envelope": {"centre": [1.95, 0, 0, 0.7854], "half_widths": [0.05, 0.03, 0.03, 0.05], "n": 3}}
    b = specdata.job_body("nsga3", {"a": (0.6, 1.2), "s_max": [2.1, 2.5]}, ["stroke_range", "margin"], spec,
                          {"m_sc": 28.0}, "default", "coarse", "standard", 6, 2, 3, 16)
    assert b == {"kind": "optimize", "algorithm": "nsga3", "population": 6, "iterations": 2, "seed": 3,
                 "variables": {"a": [0.6, 1.2], "s_max": [2.1, 2.5]}, "objectives": ["stroke_range", "margin"],
                 "spec": spec, "params": {"m_sc": 28.0}, "resolution": "coarse", "preset": "default",
                 "final_resolution": "standard"}
    s = specdata.job_body("sample lhs", {"a": (0.6, 1.2)}, ["inv_volume", "gamma_pt"], {}, None, n=32, seed=1)
    assert s["kind"] == "sample" and s["method"] == "lhs" and s["n"] == 32 and s["seed"] == 1
    assert "population" not in s and "spec" not in s and "params" not in s and "final_resolution" not in s
    with pytest.raises(ValueError, match="two objectives"):
        specdata.job_body("nsga3", {"a": (0.6, 1.2)}, ["margin"], spec, None)
    with pytest.raises(ValueError, match="one design variable"):
        specdata.job_body("nsga3", {}, ["margin", "stroke_range"], spec, None)


RESULT = {"variable_names": ["a", "alpha", "s_max"], "objective_names": ["force_peak", "stroke_range", "margin"],
          "pareto": [{"a": 0.9, "alpha": 1.17, "inv_volume": 35.5, "gamma_pt": 3.9,
                      "variables": {"a": 0.9, "alpha": 1.17, "s_max": 2.33},
                      "objectives": {"force_peak": 69.8, "stroke_range": 0.53, "margin": 0.089}, "meets_spec": True},
                     {"a": 0.67, "alpha": 0.42, "inv_volume": 6.5, "gamma_pt": 7.25,
                      "variables": {"a": 0.67, "alpha": 0.42, "s_max": 2.41},
                      "objectives": {"force_peak": 69.1, "stroke_range": 0.61, "margin": 0.139}, "meets_spec": True},
                     {"a": 0.5, "alpha": 0.5, "inv_volume": 1.0, "gamma_pt": 1.0}]}  # a 2-variable row: skipped


def test_front_rows_names_and_a_rows_design_with_every_variable():
    rows = specdata.front_rows(RESULT)
    assert len(rows) == 2
    assert specdata.names_of(RESULT, rows) == (["a", "alpha", "s_max"], ["force_peak", "stroke_range", "margin"])
    a, alpha, params = specdata.design_of_row(rows[1], {"m_sc": 28.0, "s_max": 9.0})
    assert (a, alpha) == (0.67, 0.42) and params == {"m_sc": 28.0, "s_max": 2.41}  # the row's value wins
    assert specdata.row_label(1, rows[1], ["a", "alpha", "s_max"], ["force_peak", "margin"]) == \
        "#2: a=0.670 α=0.420 s_max=2.410 | force_peak=69.1 margin=0.139"
    assert specdata.objective_matrix(rows, ["margin", "nothing"])[0][0] == 0.089
    assert math.isnan(specdata.objective_matrix(rows, ["margin", "nothing"])[0][1])


def test_parallel_coordinates_have_an_axis_per_variable_and_objective():
    rows = specdata.front_rows(RESULT)
    sp = specdata.design_space(OPENAPI, {"parameters": {"a": {"unit": "m"}, "alpha": {"unit": "rad"},
                                                        "s_max": {"unit": "m"}}})
    fig = specdata.parcoords_figure(rows, *specdata.names_of(RESULT, rows), sp)
    par = fig.data[0]
    assert par.type == "parcoords"
    assert [d.label for d in par.dimensions] == ["a (m)", "alpha (rad)", "s_max (m)", "force_peak (N) ▼",
                                                 "stroke_range (m) ▼", "margin (1) ▲"]
    assert list(par.dimensions[2].values) == [2.33, 2.41] and list(par.dimensions[5].values) == [0.089, 0.139]
    assert list(par.line.color) == [69.8, 69.1]  # coloured by the first objective
    sel = specdata.parcoords_figure(rows, *specdata.names_of(RESULT, rows), sp, selected=1)
    assert list(sel.data[0].line.color) == [0.0, 1.0] and "selected #2" in sel.layout.title.text


# ---- the scene ----------------------------------------------------------------------------------------------
class FakeHandle(SimpleNamespace):
    def remove(self):
        self.removed = True


class FakeScene:
    """Records what a scene piece adds (name -> handle with the keyword arguments)."""

    def __init__(self):
        self.added: dict[str, FakeHandle] = {}

    def _add(self, kind, name, *args, **kw):
        h = FakeHandle(kind=kind, name=name, args=args, removed=False, visible=True, **kw)
        self.added[name] = h
        return h

    def add_line_segments(self, name, points, **kw):
        return self._add("lines", name, points=np.asarray(points), **kw)

    def add_label(self, name, text, **kw):
        return self._add("label", name, text=text, **kw)

    def add_icosphere(self, name, **kw):
        return self._add("sphere", name, **kw)

    def add_batched_meshes_simple(self, name, vertices, faces, **kw):
        h = self._add("batched", name, **kw)
        h.on_click = lambda fn: setattr(h, "click", fn) or fn
        return h


def test_axis_scales_linear_or_log():
    lin = Axis(np.array([0.5, 0.6, 0.7]))
    assert not lin.log and lin.unit(np.array([0.5, 0.7])) == pytest.approx([1 / 22, 21 / 22])
    log = Axis(np.array([1.0, 100.0]))  # spans more than LOG_RATIO: log10
    assert log.log and log.unit(np.array([10.0]))[0] == pytest.approx(0.5)
    assert log.ticks() == [1.0, 10.0, 100.0]
    flat = Axis(np.array([2.0, 2.0]))  # one value: a small range around it
    assert flat.hi > flat.lo and flat.unit(np.array([2.0]))[0] == pytest.approx(0.5)


def test_three_objective_front_spheres_axes_ticks_and_pick():
    sc = FakeScene()
    picked = []
    f = FrontPlot3Obj(sc, picked.append)
    vals = np.array([[69.8, 0.53, 0.089], [69.1, 0.61, 0.139], [70.2, 0.45, 0.05]])
    f.set_front(vals, ["force_peak (N)", "stroke_range (m)", "margin (1)"], "front")
    pos = sc.added["/front3/points"].batched_positions
    assert pos.shape == (3, 3)
    np.testing.assert_allclose(pos, f.to_scene(vals), atol=1e-6)
    # each objective's extremes sit 5 % and 95 % into the cube along its (rotated) axis
    local = (pos - FRONT3_ORIGIN) @ FRONT3_ROTATION / FRONT3_SIZE
    for j in range(3):
        lo, hi = Axis(vals[:, j]).unit(np.array([vals[:, j].min(), vals[:, j].max()]))
        assert local[:, j].min() == pytest.approx(0.05 + 0.9 * lo) and local[:, j].max() == pytest.approx(0.05 + 0.9 * hi)
        assert 0.0 < local[:, j].min() < local[:, j].max() < 1.0
    assert f.axis_titles == ["force_peak (N)", "stroke_range (m)", "margin (1)"]
    assert sc.added["/front3/axis_2"].text == "margin (1)"
    assert f.tick_texts[1] == ["0.45", "0.5", "0.55", "0.6"] and all(f.tick_texts)  # 0.45…0.61 padded 5 %
    sc.added["/front3/points"].click(SimpleNamespace(instance_index=2))
    assert picked == [2]
    f.mark(1)
    np.testing.assert_allclose(f.mark_handle.position, pos[1], atol=1e-6)
    f.mark(None)
    assert f.mark_handle.visible is False
    f.set_front(vals[:, :2], ["x", "y"])  # two objectives: the third coordinate is the cube's middle
    local = (sc.added["/front3/points"].batched_positions - FRONT3_ORIGIN) @ FRONT3_ROTATION / FRONT3_SIZE
    assert local[:, 2] == pytest.approx([0.5] * 3) and f.tick_texts[2] == []


def test_envelope_box_in_the_workspace_frame():
    edges = box_edges([0, 0, 0], [1, 2, 3])
    assert edges.shape == (12, 2, 3)
    assert sorted(np.round(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1), 9)) == [2] * 4 + [4] * 4 + [6] * 4
    sc = FakeScene()
    box = EnvelopeBox(sc)
    env = {"centre": [1.95, 0.01, -0.02, 0.8854], "half_widths": [0.1, 0.05, 0.06, 0.1]}
    box.set(env, phi_z_ref=0.7854)
    pts = box.corners.reshape(-1, 3)
    np.testing.assert_allclose(pts.mean(0), WORKSPACE_ORIGIN + [0.01, -0.02, 0.1], atol=1e-12)  # 1 rad ↦ 1 m
    np.testing.assert_allclose(np.ptp(pts, axis=0), [0.1, 0.12, 0.2], atol=1e-12)
    assert sc.added["/workspace/envelope/box"].colors == ENVELOPE_UNCHECKED
    assert "h 1.850…2.050 m" in sc.added["/workspace/envelope/label"].text
    box.set(env, 0.7854, contained=False, worst_pose=[1.85, 0.06, 0.04, 0.9854])
    assert sc.added["/workspace/envelope/box"].colors == ENVELOPE_BAD
    np.testing.assert_allclose(sc.added["/workspace/envelope/worst"].position, WORKSPACE_ORIGIN + [0.06, 0.04, 0.2])
    box.set(env, 0.7854, contained=True)
    assert sc.added["/workspace/envelope/box"].colors == ENVELOPE_OK and "— contained" in box.label.text
    box.set(None, 0.0)
    assert box.lines is None and box.corners is None


# ---- the client and the state -----------------------------------------------------------------------------
def test_client_check_design_and_design_space_calls():
    seen = []

    def handler(req):
        seen.append((req.method, req.url.path, json.loads(req.content) if req.content else None))
        return httpx.Response(200, json={"ok": True})
    c = ApiClient("http://api.test")
    c._http = httpx.Client(base_url="http://api.test", transport=httpx.MockTransport(handler))
    c.check_design({"a": 0.83, "alpha": 0.46}, {"envelope": None})
    c.parameters()
    c.openapi()
    assert seen == [("POST", "/api/v1/designs/check", {"design": {"a": 0.83, "alpha": 0.46},
                                                         "spec": {"envelope": None}}),
                    ("GET", "/api/v1/designs/parameters", None), ("GET", "/openapi.json", None)]


def test_state_parameters_of_an_n_variable_design():
    assert variable_params({"variables": {"a": 0.9, "alpha": 1.1, "s_max": 2.3, "m_sc": 20}}) == \
        {"s_max": 2.3, "m_sc": 20.0}
    assert variable_params({"a": 0.9, "alpha": 1.1}) == {} and variable_params(None) == {}
    st = SessionState(lambda msg: None)
    try:
        assert st.params() is None
        st.design_params = {"s_max": 2.3}
        assert st.params() == {"s_max": 2.3}
        st.kci_min = 0.1
        assert st.design()["params"] == {"kci_min": 0.1, "s_max": 2.3}
        st.design_params = {"kci_min": 0.2}  # a design's own kci_min (a variable) wins over the threshold box
        assert st.params() == {"kci_min": 0.2}
    finally:
        st.close()
