"""An N-variable design in the explorer (issue 15 items 1 and 2): the Map tab maps two chosen variables of
an N-variable job (the others at the selected design's values; an evaluate_batch job of the grid), a click on
that map selects the design with all its variables, and the Design tab has a slider per further variable of
the job whose drag re-evaluates through the live path.

Unit tests of the pure parts (``MapSpec.of_variables`` and its batch job, ``nvar``), then one browser test with
real parts: the real API (conftest.py), a tiny N-variable job (a, α, s_max; NSGA-III, population 6, 2
iterations, coarse) posted to the API, its front shown in the Spec tab, a design of it selected, the map of
(α, s_max) computed and clicked with the mouse in Chromium, and the s_max slider dragged.
"""

from __future__ import annotations

import re
import time

import httpx
import numpy as np
import pytest
from rpsp_explorer import nvar, specdata
from rpsp_explorer.design_map import MapGrid, axis_label
from rpsp_explorer.map_jobs import MapSpec
from rpsp_explorer.panels.map import cell_markdown

from tests._support import wait_job

from .browser_support import click_cell, new_page, new_session

BOUNDS = {"a": (0.6, 1.2), "alpha": (0.2, 1.2), "s_max": (2.1, 2.5)}


# ---- pure parts ---------------------------------------------------------------------------------------------
def test_map_of_two_variables_is_a_batch_of_the_grid_with_the_rest_fixed():
    design = {"a": 0.9, "alpha": 0.5, "s_max": 2.3, "m_sc": 28.0}
    s = MapSpec.of_variables("alpha", "s_max", BOUNDS, design, "default")
    assert (s.x, s.y, s.x_bounds, s.y_bounds) == ("alpha", "s_max", (0.2, 1.2), (2.1, 2.5))
    assert s.at == (("a", 0.9),) and s.params == (("m_sc", 28.0),) and not s.is_sweep
    job = s.job_spec(3)
    assert job["kind"] == "evaluate_batch" and job["resolution"] == "coarse" and len(job["designs"]) == 9
    # x-major, every design at a = 0.9 with the payload, s_max in its params
    assert job["designs"][0] == {"a": 0.9, "alpha": 0.2, "preset": "default", "params": {"m_sc": 28.0, "s_max": 2.1}}
    assert job["designs"][5] == {"a": 0.9, "alpha": 0.7, "preset": "default", "params": {"m_sc": 28.0, "s_max": 2.5}}
    assert [d["alpha"] for d in job["designs"]] == [0.2] * 3 + [0.7] * 3 + [1.2] * 3
    # the finer level holds the coarser one's values bit for bit (the API's cache answers them)
    fine = {(d["alpha"], d["params"]["s_max"]) for d in s.job_spec(5)["designs"]}
    assert {(d["alpha"], d["params"]["s_max"]) for d in job["designs"]} <= fine
    # a click's design: a and the payload kept, the two variables at the cell's values
    assert s.design_of(0.7, 2.5) == (0.9, 0.7, {"m_sc": 28.0, "s_max": 2.5})
    # the rows of a batch name a and α only: the map adds s_max from what it sent, in the job's order
    cols = s.columns(3, {"a": [0.9] * 9, "alpha": [0.2, 0.2, 0.2, 0.7, 0.7, 0.7, 1.2, 1.2, 1.2],
                         "volume": list(range(9)), "empty": [False] * 9})
    g = MapGrid.from_columns(cols, "alpha", "s_max")
    np.testing.assert_allclose(g.ys, [2.1, 2.3, 2.5])
    assert g.rows[1][2]["volume"] == 5 and g.rows[2][0]["volume"] == 6
    # another key than the (a, α) map of the same design; equal specs are one key
    assert s != MapSpec.of("default", design) and s == MapSpec.of_variables("alpha", "s_max", BOUNDS, design)
    # (a, s_max) fixes α; (a, α) of an N-variable design is the sweep over the job's bounds with s_max fixed
    s2 = MapSpec.of_variables("a", "s_max", BOUNDS, design)
    assert s2.at == (("alpha", 0.5),) and s2.design_of(1.2, 2.1) == (1.2, 0.5, {"m_sc": 28.0, "s_max": 2.1})
    sw = MapSpec.of_variables("a", "alpha", BOUNDS, design).job_spec(5)
    assert sw == {"kind": "sweep", "n_a": 5, "n_alpha": 5, "resolution": "coarse", "preset": "default",
                  "bounds": {"a": [0.6, 1.2], "alpha": [0.2, 1.2]}, "params": {"m_sc": 28.0, "s_max": 2.3}}
    assert "(alpha, s_max)" in s.label() and "a = 0.9" in s.label()


def test_map_of_variables_refuses_bad_choices():
    d = {"a": 0.9, "alpha": 0.5, "s_max": 2.3}
    with pytest.raises(ValueError, match="two different variables"):
        MapSpec.of_variables("s_max", "s_max", BOUNDS, d)
    with pytest.raises(ValueError, match="no bounds for variable 's_min'"):
        MapSpec.of_variables("a", "s_min", BOUNDS, d)
    with pytest.raises(ValueError, match="lo < hi"):
        MapSpec.of_variables("a", "s_max", {**BOUNDS, "s_max": (2.5, 2.5)}, d)


def test_nvar_bounds_sliders_and_steps():
    body = {"kind": "optimize", "variables": {"a": [0.6, 1.2], "alpha": [0.2, 1.2], "s_max": [2.1, 2.5]}}
    assert nvar.job_bounds(body) == BOUNDS and list(nvar.job_bounds(body)) == ["a", "alpha", "s_max"]
    assert nvar.job_bounds({"kind": "sweep", "n_a": 5}) == {} and nvar.job_bounds(None) == {}
    # a design of the job: one slider per variable but a and α, at its value
    assert nvar.slider_variables(BOUNDS, {"s_max": 2.31, "m_sc": 28.0}) == [("s_max", 2.1, 2.5, 2.31)]
    # a 2-variable design (no s_max of its own): none
    assert nvar.slider_variables(BOUNDS, {}) == [] and nvar.slider_variables(BOUNDS, {"kci_min": 0.1}) == []
    assert nvar.slider_variables({"a": (0.6, 1.2), "alpha": (0.2, 1.2)}, {"s_max": 2.3}) == []
    assert nvar.slider_step(2.1, 2.5) == 0.002 and nvar.slider_step(0.0, 1.0) == 0.005
    assert nvar.slider_step(0.0, 300.0) == 2.0 and nvar.slider_step(1.0, 1.0) == 0.001
    assert nvar.design_values(0.9, 0.5, {"s_max": 2.3}) == {"a": 0.9, "alpha": 0.5, "s_max": 2.3}
    assert axis_label("alpha") == "α (rad)" and axis_label("s_max", "m") == "s_max (m)" and axis_label("g") == "g"


def test_cell_text_of_an_n_variable_map_names_the_mapped_variable():
    row = {"a": 0.9, "alpha": 0.7, "volume": 0.01, "volume_error": None, "inv_volume": 100.0,
           "gamma_pt": 2.0, "gamma_pt_error": None, "n_feasible": 12, "kci_max": 0.8, "empty": False}
    g = MapGrid(xs=np.array([0.2, 0.7]), ys=np.array([2.1, 2.5]), rows=[[row, row], [row, row]], x="alpha", y="s_max")
    text = cell_markdown(g, 1, 1)
    assert text.startswith("**Map cell** (2, 2) of 2×2: a = 0.9000 m, α = 0.7000 rad, s_max = 2.5 (coarse)")


# ---- the browser ---------------------------------------------------------------------------------------------
PRESET = "small envelope only (±5 cm, ±0.03 rad)"


def _wait(cond, timeout_s: float, what: str, step: float = 0.1):
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        got = cond()
        if got:
            return got
        time.sleep(step)
    raise AssertionError(f"timed out after {timeout_s:.0f} s: {what}")


def _tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click(timeout=120_000)
    time.sleep(0.3)


def _pick(page, combobox: str, option: str) -> None:
    page.get_by_role("combobox", name=combobox).click(timeout=60_000)
    page.get_by_role("option", name=option, exact=True).click(timeout=60_000)


def _vt_cell(page) -> str:
    got = page.evaluate("""() => {
        const t = [...document.querySelectorAll('table')].find(t => t.innerText.includes('feasible pts')
                                                                    && t.innerText.includes('V_T'));
        const td = t && t.querySelector('tbody td');
        return td ? td.innerText.trim() : '';
    }""")
    return got or ""


@pytest.mark.browser
@pytest.mark.timeout(900)
def test_map_of_two_job_variables_click_and_variable_slider(browser, explorer, api_url, shots_dir):
    # a tiny N-variable job, posted to the API directly
    p = specdata.preset(PRESET)
    body = specdata.job_body("nsga3", p.variables, list(p.objectives), p.spec, None, "default", "coarse", "coarse",
                             population=6, iterations=2, seed=0)
    assert sorted(body["variables"]) == ["a", "alpha", "s_max"]
    job_id = httpx.post(f"{api_url}/api/v1/jobs", json=body, timeout=60).json()["id"]
    explorer.shared.register_job(job_id, body)
    with httpx.Client(base_url=api_url, timeout=30) as api:
        job = wait_job(api, job_id, timeout=400, poll=1.0)
    assert job["status"] == "succeeded", job

    page = new_page(browser)
    ctx, errors = page.context, page.console_errors
    page.set_default_timeout(120_000)
    try:
        before = set(explorer.sessions)
        page.goto(explorer.url)
        s = new_session(explorer, before)
        st = s.state
        spec = s.panels.spec  # waits for the tabs built after the first frame
        _wait(lambda: spec.space is not None, 180, "the Spec tab's design space")
        _wait(lambda: "map" in vars(s.panels) and s.panels.map.computation is not None, 300, "the page's load")

        # the job's front in the Spec tab; select one of its designs in the tab's dropdown
        spec.refresh_jobs()
        spec.load_front(job_id)
        assert spec.front, "the job's front is empty"
        k = len(spec.front) // 2
        row = spec.front[k]
        _tab(page, "Spec")
        page.get_by_role("combobox", name="Spec front design").click()
        page.get_by_role("option", name=re.compile(rf"^#{k + 1}: ")).first.click()
        v = row["variables"]
        _wait(lambda: (st.a, st.alpha, st.design_params.get("s_max")) == (v["a"], v["alpha"], v["s_max"]), 60,
              "the front design selected")

        # the Design tab shows an s_max slider with the job's bounds, at the design's value
        design = s.panels.design
        _wait(lambda: "s_max" in design.var_sliders and design.fold_vars.visible, 30, "the s_max slider")
        sl = design.var_sliders["s_max"]
        assert (sl.min, sl.max) == (2.1, 2.5) and sl.value == pytest.approx(v["s_max"])

        # the Map tab offers the job's variables; map (α, s_max)
        mp = s.panels.map
        _wait(lambda: mp.dd_x.options == ("a", "alpha", "s_max") or list(mp.dd_x.options) == ["a", "alpha", "s_max"],
              30, "the job's variables in Map x")
        _tab(page, "Map")
        _pick(page, "Map x", "alpha")
        _pick(page, "Map y", "s_max")
        t0 = time.time()
        levels = explorer.shared.map_levels

        def mapped():
            c = mp.computation
            return c if c is not None and (c.spec.x, c.spec.y) == ("alpha", "s_max") and (c.done or c.failed) \
                and mp.drawn_grid is c.grid else None
        comp = _wait(mapped, 600, "the (alpha, s_max) map", step=0.3)
        assert not comp.failed, comp.describe()
        print(f"\n[measure] (α, s_max) map, levels {levels}: jobs "
              f"{[(t['n'], round(t['job_s'], 1)) for t in comp.timings]} s; dropdown → finest grid drawn "
              f"{time.time() - t0:.1f} s")
        g = comp.grid
        assert g.shape == (levels[-1], levels[-1]) and (g.x, g.y) == ("alpha", "s_max")
        assert comp.spec.at == (("a", v["a"]),) and dict(comp.spec.params) == {}
        np.testing.assert_allclose([g.xs[0], g.xs[-1], g.ys[0], g.ys[-1]], [0.2, 1.2, 2.1, 2.5])
        assert mp.plane.ylabel.text == "s_max (m) ↑" and mp.plane.xlabel.text == "α (rad) →"
        # the rows are the API's for those designs: one cell against POST /designs/evaluate
        ev = httpx.post(f"{api_url}/api/v1/designs/evaluate", timeout=120, json={
            "design": {"a": v["a"], "alpha": float(g.xs[1]), "params": {"s_max": float(g.ys[2])}},
            "resolution": "coarse"}).json()
        assert g.rows[1][2]["volume"] == ev["volume"] and g.rows[1][2]["empty"] == ev["empty"]
        # the shown front's designs are marked (by their α and s_max), the selected design ringed
        assert "front" in mp.plane._marks and mp.plane._marks["selected"].visible
        # one computation for every browser: the same spec gives the same computation
        assert explorer.shared.design_map(comp.spec) is comp
        text = page.evaluate("() => document.body.innerText")
        assert "(alpha, s_max)" in text and f"{g.shape[0]}×{g.shape[1]} shown" in text

        # a mouse click on a feasible cell whose s_max is not the selected one selects that cell's design
        dx, dy = g.step()
        cells = [(i, j) for i in range(g.shape[0]) for j in range(g.shape[1])
                 if g.classes[i, j] == "feasible" and abs(g.ys[j] - v["s_max"]) > dy]
        assert cells, f"no feasible cell away from s_max = {v['s_max']}: {g.counts()}"
        i, j = cells[len(cells) // 2]
        assert mp.plane.grid is g  # click_cell clicks the cells of the plane's grid
        click_cell(page, s, i, j)
        _wait(lambda: mp.picked is not None and mp.picked[:2] == (i, j), 30, f"the click on cell ({i}, {j})")
        _wait(lambda: st.design_params.get("s_max") == float(g.ys[j]), 30, "the cell's design selected")
        assert abs(st.design_params["s_max"] - g.ys[j]) <= dy / 2 + 1e-12  # within one cell: the cell's own
        assert abs(st.alpha - g.xs[i]) <= dx / 2 + 1e-12 and st.a == v["a"]
        assert st.design()["params"] == {"s_max": float(g.ys[j])} and st.model.s_max == float(g.ys[j])
        page.get_by_text(f"Map cell ({i + 1}, {j + 1}) of {g.shape[0]}×{g.shape[1]}").first.wait_for(timeout=30_000)
        _wait(lambda: design.var_sliders.get("s_max") is not None
              and design.var_sliders["s_max"].value == pytest.approx(float(g.ys[j])), 30, "the slider follows")
        page.screenshot(path=str(shots_dir / "nvar_01_map_click.png"))

        # drag the s_max slider in the Design tab: V_T changes on the page, refined to standard at rest
        _tab(page, "Design")
        page.wait_for_function("s => document.body.innerText.includes(s)", arg=f"s_max = {g.ys[j]:.4g}",
                               timeout=60_000)
        _wait(lambda: _vt_cell(page) not in ("", "—"), 90, "V_T of the clicked design on the page")
        v0 = _vt_cell(page)
        thumbs = page.get_by_role("slider")
        thumb = thumbs.nth(2)  # a, α, then s_max (the folder below them)
        tb = thumb.bounding_box()
        track = thumb.locator("xpath=..").bounding_box()
        sx, sy = tb["x"] + tb["width"] / 2, tb["y"] + tb["height"] / 2
        # towards the far end of the s_max range from the clicked value
        sign = -1.0 if g.ys[j] > 2.3 else 1.0
        s_before, rebuilt = st.design_params["s_max"], []
        orig = s.view.rebuild
        s.view.rebuild = lambda m: (rebuilt.append(m.s_max), orig(m))[1]
        try:
            page.mouse.move(sx, sy)
            page.mouse.down()
            t0 = time.perf_counter()
            for step in range(1, 13):
                page.mouse.move(sx + sign * step * track["width"] / 30, sy)
                time.sleep(0.05)
            page.mouse.up()
        finally:
            s.view.rebuild = orig
        _wait(lambda: st.design_params.get("s_max") != s_before, 30, "s_max moved by the drag")
        s_end = st.design_params["s_max"]
        assert 2.1 <= s_end <= 2.5 and (s_end - s_before) * sign > 0, (s_before, s_end)
        assert rebuilt and rebuilt[-1] == s_end and st.model.s_max == s_end  # the machine of the new s_max
        page.wait_for_function("v0 => { const t = [...document.querySelectorAll('table')].find(t => "
                               "t.innerText.includes('feasible pts')); return t && t.querySelector('tbody td')"
                               ".innerText.trim() !== v0; }", arg=v0, timeout=90_000)
        page.wait_for_function("s => document.body.innerText.includes(s) && "
                               "document.body.innerText.includes('(standard)')", arg=f"s_max = {s_end:.4g}",
                               timeout=120_000)
        changed = time.perf_counter() - t0
        v1 = _vt_cell(page)
        assert v1 != v0 and design.live.in_flight_max == 1
        # the page's V_T is the API's at standard for the design with the dragged s_max
        want = httpx.post(f"{api_url}/api/v1/designs/evaluate", timeout=180, json={
            "design": st.design(), "resolution": "standard"}).json()
        assert st.design()["params"]["s_max"] == s_end
        if want.get("volume") is not None:
            assert float(v1.split("±")[0]) == pytest.approx(want["volume"], abs=6e-5)
        else:  # an empty workspace: the panel's placeholder (fmt of None) and the reason in its heading
            assert v1 == "—" and want.get("empty"), (v1, want)
            assert "empty workspace" in page.evaluate("() => document.body.innerText")
        print(f"[measure] s_max slider dragged {s_before:.4g} → {s_end:.4g} ({len(rebuilt)} redraws): standard "
              f"V_T on the page {changed:.2f} s after the drag began")
        page.screenshot(path=str(shots_dir / "nvar_02_slider.png"))

        # a 2-variable design hides the variable sliders
        s.set_design(0.83, 0.46)
        assert st.design_params == {} and not design.fold_vars.visible and design.var_sliders == {}
        assert errors == [], errors
    finally:
        ctx.close()
