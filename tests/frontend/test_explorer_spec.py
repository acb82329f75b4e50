"""The Spec tab in a real browser (Debian's Chromium via Playwright) against the real API (conftest.py):
a spec picked from the presets and edited in its fields is checked with ``POST /designs/check`` (meets_spec
true for a contained envelope, false with the violation for a violated one, the numbers equal to the
endpoint's), the sizing table per duty cycle and per leg, a small N-variable job run from the panel whose
front appears as clickable spheres and parallel coordinates, and selecting a design of it (a sphere
clicked, or the dropdown) sets every variable of the design.

One page serves the module; each test sets up what it needs on it (``ensure_spec_front`` runs the job once).
"""

from __future__ import annotations

import io
import math
import re
import time

import httpx
import numpy as np
import pytest
from PIL import Image
from rpsp_explorer.drawing import WORKSPACE_ORIGIN
from rpsp_explorer.panels.common import fmt
from rpsp_explorer.session import CAMERA, CAMERA_FOV

from .browser_support import canvas_box, new_page, new_session
from .browser_support import project as _project

pytestmark = [pytest.mark.browser, pytest.mark.timeout(600)]


def canvas_pixels(page) -> np.ndarray:
    box = canvas_box(page)
    png = page.screenshot(clip={"x": box["x"], "y": box["y"], "width": box["width"], "height": box["height"]},
                          timeout=90_000)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def red_pixels(img: np.ndarray) -> int:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((r > 150) & (g < 90) & (b < 90)).sum())


def open_tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()
    time.sleep(0.3)


SMALL = "small envelope only (±5 cm, ±0.03 rad)"
HEAVE = "small envelope (±5 cm, ±0.03 rad) + heave"
README = "README: sizing to a spec (28 kg cabin)"


def body_text(page) -> str:
    return page.evaluate("() => document.body.innerText")


@pytest.fixture(scope="module")
def spec_page(browser, explorer, shots_dir):
    """A page of its own, loaded, with its session (``pg.session``) and its console errors."""
    pg = new_page(browser)
    pg.set_default_timeout(120_000)  # a starved software renderer (load 20 on 2 cores) lays the panel out late
    before = set(explorer.sessions)
    pg.goto(explorer.url)
    pg.session = new_session(explorer, before)
    pg.wait_for_selector("canvas", timeout=60_000)
    spec = pg.session.panels.spec
    deadline = time.time() + 120
    while time.time() < deadline and not spec.var_inputs:  # the design space came from the API
        time.sleep(0.2)
    assert spec.var_inputs, "the design space was not loaded from the API"
    pg.spec_front = None
    yield pg
    pg.context.close()


def pick(page, combobox: str, option: str) -> None:
    page.get_by_role("combobox", name=combobox).click()
    page.get_by_role("option", name=option, exact=True).click()


def expand(page, folder: str, probe_label: str) -> None:
    """Open a folder of the panel unless the box ``probe_label`` is already visible."""
    if not page.get_by_label(probe_label, exact=True).is_visible():
        page.get_by_text(folder, exact=True).first.click()
        page.get_by_label(probe_label, exact=True).wait_for(state="visible", timeout=10_000)


def type_number(page, label: str, value: str) -> None:
    box = page.get_by_label(label, exact=True)
    box.fill(value)
    box.press("Enter")


def check_and_wait(page, spec, timeout_s: float = 60.0) -> dict:
    """Click "Check selected design" and wait for the panel's new answer."""
    old = spec.last_check
    page.get_by_role("button", name="Check selected design").click()
    deadline = time.time() + timeout_s
    while time.time() < deadline and spec.last_check is old:
        time.sleep(0.1)
    assert spec.last_check is not old, "no check answer"
    page.wait_for_function("() => document.body.innerText.includes('Checked design')", timeout=20_000)
    return spec.last_check


def api_check(api_url, design, spec) -> dict:
    r = httpx.post(f"{api_url}/api/v1/designs/check", json={"design": design, "spec": spec}, timeout=120)
    assert r.status_code == 200, r.text
    return r.json()


def test_contained_envelope_meets_the_spec_and_a_violated_one_does_not(spec_page, api_url, shots_dir):
    page, s = spec_page, spec_page.session
    spec = s.panels.spec
    s.set_design(0.83, 0.46)  # Table I mogeo_1, no further parameters
    open_tab(page, "Spec")
    pick(page, "Spec preset", SMALL)
    deadline = time.time() + 15
    while time.time() < deadline and spec.spec().get("envelope", {}).get("half_widths") != [0.05, 0.03, 0.03, 0.05]:
        time.sleep(0.1)
    got = check_and_wait(page, spec)
    assert got["design"] == {"a": 0.83, "alpha": 0.46, "preset": "default"}
    want = api_check(api_url, got["design"], got["spec"])
    assert want["meets_spec"] is True and want["envelope"]["contained"] is True
    page.get_by_text("meets_spec: true").first.wait_for(timeout=15_000)
    text = body_text(page)
    assert f"margin {fmt(want['envelope']['margin'])}" in text
    assert f"0 of {want['envelope']['n_points']} check points infeasible" in text
    # the box in the workspace view, green (contained), centred on the envelope (φz relative to the pose's)
    box = spec.envelope_box
    assert box.lines is not None and tuple(box.lines.colors.reshape(-1, 3)[0]) == (30, 170, 60)
    np.testing.assert_allclose(box.corners.reshape(-1, 3).mean(0),
                               WORKSPACE_ORIGIN + [0.0, 0.0, 0.7854 - s.state.pose[3]], atol=1e-9)
    np.testing.assert_allclose(np.ptp(box.corners.reshape(-1, 3), axis=0), [0.06, 0.06, 0.1], atol=1e-9)
    page.screenshot(path=str(shots_dir / "spec_01_contained.png"))

    # widen the envelope in its fields: ±0.3 rad roll and pitch, ±0.3 m heave → not contained
    red_before = red_pixels(canvas_pixels(page))
    expand(page, "Envelope", "Envelope half-width φx (rad)")
    for label in ("Envelope half-width h (m)", "Envelope half-width φx (rad)", "Envelope half-width φy (rad)"):
        type_number(page, label, "0.3")
    deadline = time.time() + 15
    while time.time() < deadline and spec.spec().get("envelope", {}).get("half_widths") != [0.3, 0.3, 0.3, 0.05]:
        time.sleep(0.1)
    assert spec.spec()["envelope"]["half_widths"] == [0.3, 0.3, 0.3, 0.05]
    got = check_and_wait(page, spec)
    want = api_check(api_url, got["design"], got["spec"])
    assert want["meets_spec"] is False and want["envelope"]["contained"] is False
    page.get_by_text("meets_spec: false").first.wait_for(timeout=15_000)
    text = body_text(page)
    env = want["envelope"]
    assert "NOT contained" in text and f"margin {fmt(env['margin'])}" in text
    assert f"{env['n_infeasible']} of {env['n_points']} check points infeasible" in text
    assert want["reasons"][0] in text  # the API's own sentence names the violation
    for name, count in env["violations"].items():
        assert f"{name} {count}" in text
    assert tuple(box.lines.colors.reshape(-1, 3)[0]) == (220, 30, 30)
    time.sleep(1.0)
    page.screenshot(path=str(shots_dir / "spec_02_violated.png"))
    print(f"\n[measure] envelope box: red pixels {red_before} (contained, green) → "
          f"{red_pixels(canvas_pixels(page))} (violated, red)")
    assert page.console_errors == [], page.console_errors


def test_sizing_table_per_duty_cycle_and_leg(spec_page, api_url):
    page, s = spec_page, spec_page.session
    spec = s.panels.spec
    s.set_design(0.83, 0.46)
    open_tab(page, "Spec")
    pick(page, "Spec preset", README)
    deadline = time.time() + 10
    while time.time() < deadline and spec.payload() != {"m_sc": 28.0}:
        time.sleep(0.1)
    got = check_and_wait(page, spec)
    assert got["design"]["params"] == {"m_sc": 28.0}  # the README's payload
    want = api_check(api_url, got["design"], got["spec"])
    page.wait_for_function("() => document.body.innerText.includes('Duty cycle roll')", timeout=15_000)
    text = body_text(page)
    assert f"meets_spec: {str(want['meets_spec']).lower()}" in text
    assert [c["name"] for c in want["duty_cycles"]] == ["heave", "roll"]
    for c in want["duty_cycles"]:
        assert f"Duty cycle {c['name']}" in text
        # each leg's force peak, RMS, speed peak and power peak, as the endpoint gives them
        for key, label, nd in (("force_peak", "force peak (N)", 2), ("force_rms", "force RMS (N)", 2),
                               ("speed_peak", "speed peak (m/s)", 4), ("leg_power_peak", "power peak (W)", 2)):
            row = "\t".join([label, *(fmt(v, nd) for v in c[key])])
            assert row in text, (row, text[:3000])
        assert f"energy per cycle: net {fmt(c['energy'], 3)} J, positive part {fmt(c['energy_positive'], 3)} J" in text
    assert f"margin {fmt(want['envelope']['margin'])}" in text


def ensure_spec_front(page, shots_dir) -> dict:
    """The small N-variable job (3 variables a, α, s_max; 3 objectives stroke_range, force_peak, margin;
    NSGA-III, population 6, 2 iterations, coarse) run from the panel once; its front loaded."""
    if page.spec_front is not None:
        return page.spec_front
    s = page.session
    spec = s.panels.spec
    open_tab(page, "Spec")
    pick(page, "Spec preset", HEAVE)
    deadline = time.time() + 10
    while time.time() < deadline and spec.chosen_objectives() != ["force_peak", "stroke_range", "margin"]:
        time.sleep(0.1)
    assert sorted(spec.chosen_variables()) == ["a", "alpha", "s_max"]
    assert sorted(spec.chosen_objectives()) == ["force_peak", "margin", "stroke_range"]
    type_number(page, "Spec job population", "6")
    type_number(page, "Spec job iterations", "2")
    pick(page, "Spec job resolution", "coarse")
    pick(page, "Final resolution", "coarse")
    deadline = time.time() + 10
    while time.time() < deadline and (spec.num_pop.value, spec.dd_final.value) != (6, "coarse"):
        time.sleep(0.1)
    body = spec.job_body()
    assert body["kind"] == "optimize" and body["population"] == 6 and body["iterations"] == 2
    assert sorted(body["variables"]) == ["a", "alpha", "s_max"]
    t0 = time.perf_counter()
    page.get_by_role("button", name="Run spec job").click()
    page.wait_for_function(r"() => /Spec job \S+ — status (succeeded|failed|cancelled) \((\d+) %\)/"
                           r".test(document.body.innerText)", timeout=300_000)
    wall = time.perf_counter() - t0
    m = re.search(r"Spec job (\S+) — status (\w+) \((\d+) %\)", body_text(page))
    assert m.group(2) == "succeeded" and m.group(3) == "100", m.group(0)
    deadline = time.time() + 30
    while time.time() < deadline and not (spec.front and spec.front3.points is not None):
        time.sleep(0.2)
    assert spec.front, "the job's front was not loaded"
    page.spec_front = {"job_id": spec.front_job, "wall_s": wall}
    page.screenshot(path=str(shots_dir / "spec_03_front.png"))
    return page.spec_front


def test_n_variable_job_front_as_spheres_and_parallel_coordinates(spec_page, api_url, shots_dir):
    page, s = spec_page, spec_page.session
    rec = ensure_spec_front(page, shots_dir)
    print(f"\n[measure] N-variable job (3 variables, 3 objectives, NSGA-III 6 x 2, coarse) from the panel: "
          f"{rec['wall_s']:.1f} s to 100 %")
    spec = s.panels.spec
    res = httpx.get(f"{api_url}/api/v1/jobs/{rec['job_id']}/result?rows=false", timeout=30).json()
    assert res["variable_names"] == ["a", "alpha", "s_max"]
    assert res["objective_names"] == ["force_peak", "stroke_range", "margin"]  # the API's order
    assert len(spec.front) == len(res["pareto"]) >= 1
    # the spheres: one per front design, at the design's three objectives, with named axes and tick values
    f3 = spec.front3
    assert f3.points is not None and len(f3.points.batched_positions) == len(res["pareto"])
    vals = np.array([[p["objectives"][n] for n in res["objective_names"]] for p in res["pareto"]])
    np.testing.assert_allclose(f3.values, vals)
    np.testing.assert_allclose(f3.points.batched_positions, f3.to_scene(vals), atol=1e-5)
    assert f3.axis_titles == ["force_peak (N)", "stroke_range (m)", "margin (1)"]
    assert all(len(t) >= 1 for t in f3.tick_texts), f3.tick_texts
    # the parallel coordinates: one axis per variable and objective, one line per design, on the page
    fig = spec.plot_par.figure
    par = fig.data[0]
    assert par.type == "parcoords" and len(par.dimensions) == 6
    assert [d.label for d in par.dimensions][:3] == ["a (m)", "alpha (rad)", "s_max (m)"]
    assert list(par.dimensions[5].values) == pytest.approx([p["objectives"]["margin"] for p in res["pareto"]])
    page.wait_for_function("() => document.querySelectorAll('.parcoords, g.parcoords').length > 0",
                           timeout=60_000)
    page.wait_for_function("() => document.body.innerText.includes('s_max (m)')", timeout=30_000)
    # the dropdown of the front's designs
    assert len(spec.dd_design.options) == len(res["pareto"]) + 1
    assert page.console_errors == [], page.console_errors


def _wait_selected(s, row, timeout_s=20.0) -> None:
    st = s.state
    want = row["variables"]
    deadline = time.time() + timeout_s
    while time.time() < deadline and not (st.a == want["a"] and st.alpha == want["alpha"]
                                          and st.design_params.get("s_max") == want["s_max"]):
        time.sleep(0.1)


def test_clicking_a_sphere_selects_the_design_with_all_its_variables(spec_page, shots_dir):
    page, s = spec_page, spec_page.session
    ensure_spec_front(page, shots_dir)
    spec, st = s.panels.spec, s.state
    job_spec = spec.front_spec
    assert job_spec is not None
    # another spec in the boxes since the front was loaded (as another test, or an engineer, leaves them)
    open_tab(page, "Spec")
    pick(page, "Spec preset", README)
    deadline = time.time() + 10
    while time.time() < deadline and spec.spec() == job_spec:
        time.sleep(0.1)
    assert spec.spec() != job_spec
    s.set_design(0.5, math.pi / 4)  # none of the front's designs is selected
    cam = s.client.camera
    cam.position, cam.look_at, cam.up_direction = CAMERA
    cam.fov = CAMERA_FOV
    time.sleep(1.5)
    box = canvas_box(page)
    # a sphere whose screen point is the canvas (not under a notification or a label) and away from the
    # other spheres (the click selects the nearest sphere under the mouse)
    xy = np.array([_project(s.client.camera, p, box["width"], box["height"])
                   for p in spec.front3.to_scene(spec.front3.values)])
    k, x, y = None, 0.0, 0.0
    for i in np.argsort([-np.min(np.delete(np.hypot(*(xy - xy[i]).T), i), initial=1e9) for i in range(len(xy))]):
        x, y = xy[i]
        if 0 < x < box["width"] and 0 < y < box["height"] and page.evaluate(
                "([x, y]) => document.elementFromPoint(x, y)?.tagName", [box["x"] + x, box["y"] + y]) == "CANVAS":
            k = int(i)
            break
    assert k is not None, "no sphere of the front is clickable in the view"
    row = spec.front[k]
    page.mouse.click(box["x"] + x, box["y"] + y)
    _wait_selected(s, row)
    page.screenshot(path=str(shots_dir / "spec_04_sphere_click.png"))
    v = row["variables"]
    assert (st.a, st.alpha) == (v["a"], v["alpha"]), "clicking the sphere did not select its design"
    assert st.design_params == {"s_max": v["s_max"]}
    assert st.model.s_max == v["s_max"] and st.model.a == v["a"]
    assert st.design()["params"]["s_max"] == v["s_max"]
    assert spec.selected_index == k and spec.front3.mark_handle.visible
    # the selected design is checked against the job's spec: meets it, as the job said
    deadline = time.time() + 60
    while time.time() < deadline and (spec.last_check is None or spec.last_check["design"].get("params", {})
                                      .get("s_max") != v["s_max"]):
        time.sleep(0.2)
    assert spec.last_check["design"]["params"]["s_max"] == v["s_max"]
    assert spec.last_check["spec"] == job_spec, "the front's design was not checked against its job's spec"
    assert spec.last_check["result"]["meets_spec"] is row["meets_spec"] is True
    page.wait_for_function("() => document.body.innerText.includes('Selected #')", timeout=15_000)
    text = body_text(page)
    assert "met the job's spec" in text and "are back" in text, text[:2000]


def test_the_front_dropdown_selects_a_design_with_all_its_variables(spec_page, shots_dir):
    page, s = spec_page, spec_page.session
    ensure_spec_front(page, shots_dir)
    spec, st = s.panels.spec, s.state
    s.set_design(0.5, math.pi / 4)  # another design first
    assert st.design_params == {}
    open_tab(page, "Spec")
    k = len(spec.front) - 1
    row = spec.front[k]
    page.get_by_role("combobox", name="Spec front design").click()
    page.get_by_role("option", name=re.compile(rf"^#{k + 1}: ")).first.click()
    _wait_selected(s, row)
    v = row["variables"]
    assert (st.a, st.alpha) == (v["a"], v["alpha"]) and st.design_params == {"s_max": v["s_max"]}
    assert st.model.s_max == v["s_max"]
    # the Pose tab's numbers are for that design (its s_max in the leg limits)
    assert spec.selected_index == k
    assert page.console_errors == [], page.console_errors
