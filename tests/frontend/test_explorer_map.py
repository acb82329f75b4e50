"""The design map (issue 15 item 1): unit tests of its colour scale, legend, reason classes, grid and cell
lookup (no browser), and browser tests against the real API and explorer (Debian's Chromium via Playwright):
the map appears and refines, a mouse click on the map's plane in the 3D view selects the design of the cell
under it and the Map tab shows that cell's numbers, the feasibility map's legend counts the classes, and a
second browser reuses the map's jobs.

The click is a real one: the test projects the cell's centre with the browser's camera (the same perspective
formula as the front-sphere click of test_explorer_browser.py), moves the mouse there and clicks; viser's
client raycasts the plane and sends the click's ray to Python, which finds the cell (MapPlane.cell_of_ray).
"""

from __future__ import annotations

import math
import time

import httpx
import numpy as np
import pytest
import viser
from rpsp_explorer.design_map import (
    EMPTY,
    FAILED_CLASS,
    FEASIBLE,
    KCI_CLASS,
    MAP_ORIGIN,
    MAP_SIZE,
    RESOLUTION_CLASS,
    VIRIDIS,
    ColourScale,
    MapGrid,
    MapPlane,
    categories,
    image_of,
    legend_html,
    reason_class,
)
from rpsp_explorer.map_jobs import MapSpec, levels_from_env
from rpsp_explorer.panels.design import pm
from rpsp_explorer.panels.map import cell_markdown
from rpsp_explorer.testing import free_port

from .browser_support import click_cell, new_page, new_session

# the core's sentences (rpsp.objectives.evaluate._evaluate_grid), as the API's sweep rows carry them
KCI_REASON = "kci: largest KCI over poses meeting every other constraint is 0.02491 < kci_min 0.05"
GEO_REASON = ("geometry: no pose meets the stroke, slider, tilt and joint-angle constraints; the closest probed pose "
              "(h=1.892 m, φx=-0.567, φy=-0.044, φz=1.614 rad) violates slider_undefined, slider_max, joint_angle "
              "(normalised excess 1.03; violations over the probe: slider_max 40/81)")
GEO1_REASON = ("geometry: no pose meets the stroke, slider, tilt and joint-angle constraints; the closest probed "
               "pose (h=1.824 m, φx=-0.044, φy=-0.044, φz=0.829 rad) violates slider_max (normalised excess 0.882; "
               "violations over the probe: slider_max 81/81)")
RES_REASON = ("resolution: 3 cell centre(s) are feasible but none of their 2⁴ sub-points at 12×8: the feasible set "
              "is thinner than this grid resolves (largest KCI 0.0512); evaluate at a finer resolution")


# ---- unit tests (no browser) ---------------------------------------------------------------------------
def test_reason_class_names_the_constraint_that_empties_the_design():
    assert reason_class(False, None) == "feasible"
    assert reason_class(True, KCI_REASON) == KCI_CLASS
    assert reason_class(True, GEO_REASON) == "geometry: slider_undefined, slider_max, joint_angle"
    assert reason_class(True, GEO1_REASON) == "geometry: slider_max"
    assert reason_class(True, RES_REASON) == RESOLUTION_CLASS
    assert reason_class(None, None, failed=True) == FAILED_CLASS
    assert reason_class(True, "tilt: something new") == "tilt"
    assert reason_class(True, None) == "empty (no reason given)"


def test_colour_scale_ends_ticks_and_empty_cells():
    s = ColourScale.of(np.array([0.0043, 0.02, np.nan, 0.11]))
    assert s.log and s.lo == pytest.approx(0.0043) and s.hi == pytest.approx(0.11)  # > 10x: log scale
    c = s.colours(np.array([0.0043, 0.11, np.nan]))
    assert tuple(c[0]) == tuple(VIRIDIS[0].astype(int)) and tuple(c[1]) == tuple(VIRIDIS[-1].astype(int))
    assert tuple(c[2]) == EMPTY
    ticks = s.ticks()
    assert [v for v, _ in ticks] == [0.01, 0.1]  # the decades inside 0.0043 … 0.11
    assert all(0 <= t <= 1 for _, t in ticks)
    assert ticks[0][1] == pytest.approx((math.log10(0.01) - math.log10(0.0043)) / (math.log10(0.11) - math.log10(0.0043)))
    lin = ColourScale.of(np.array([2.4, 8.8]))
    assert not lin.log and [v for v, _ in lin.ticks()] == [4.0, 6.0, 8.0]
    mid = lin.colours(np.array([5.6]))[0]  # half way: viridis' middle stop
    assert tuple(mid) == tuple(VIRIDIS[4].astype(int))
    assert ColourScale.of(np.array([np.nan])) is None


def test_categories_order_and_colours():
    cls = np.array([["feasible", "geometry: slider_max", KCI_CLASS],
                    ["geometry: tilt", "geometry: slider_max", FAILED_CLASS]], object)
    cats = categories(cls)
    assert list(cats) == ["feasible", KCI_CLASS, "geometry: slider_max", "geometry: tilt", FAILED_CLASS]
    assert cats["feasible"] == FEASIBLE
    assert len(set(cats.values())) == len(cats)  # every class its own colour


def _rows(n_a=3, n_al=4, shuffle=True):
    """Columns of an n_a × n_al sweep, a-major as the API gives them (shuffled to check placement)."""
    a = np.linspace(0.45, 1.5, n_a)
    al = np.linspace(0.0, math.pi / 2, n_al)
    rows = []
    for i, x in enumerate(a):
        for j, y in enumerate(al):
            empty = j == 0
            rows.append({"a": float(x), "alpha": float(y), "empty": empty, "failed": False,
                         "empty_reason": KCI_REASON if empty else None, "volume": None if empty else 0.01 * (i + 1) * (j + 1),
                         "inv_volume": None if empty else 1 / (0.01 * (i + 1) * (j + 1)),
                         "gamma_pt": None if empty else 2.0 + i + j, "kci_max": 0.3})
    if shuffle:
        rows = [rows[k] for k in np.random.default_rng(0).permutation(len(rows))]
    return {k: [r[k] for r in rows] for k in rows[0]}, a, al


def test_grid_from_columns_extent_and_cell_lookup():
    cols, a, al = _rows()
    g = MapGrid.from_columns(cols)
    assert g.shape == (3, 4)
    assert g.rows[2][1]["a"] == a[2] and g.rows[2][1]["alpha"] == al[1]
    dx, dy = a[1] - a[0], al[1] - al[0]
    assert g.extent() == pytest.approx((a[0] - dx / 2, a[-1] + dx / 2, al[0] - dy / 2, al[-1] + dy / 2))
    for i in range(3):
        for j in range(4):
            assert g.cell_at(a[i], al[j]) == (i, j)
            # anywhere inside the cell: the same cell; just past its edge: the neighbour
            assert g.cell_at(a[i] + 0.49 * dx, al[j] - 0.49 * dy) == (i, j)
    assert g.cell_at(a[0] + 0.51 * dx, al[0]) == (1, 0)
    assert g.cell_at(a[0] - 0.51 * dx, al[0]) is None
    assert g.cell_at(a[-1] + dx / 2, al[-1] + dy / 2) == (2, 3)  # the far corner belongs to the last cell
    v = g.field("volume")
    assert np.isnan(v[:, 0]).all() and v[1, 2] == pytest.approx(0.01 * 2 * 3)
    assert g.counts() == {"feasible": 9, KCI_CLASS: 3}
    with pytest.raises(ValueError, match="not a 3 x 4 grid"):
        MapGrid.from_columns({k: vals[:-1] for k, vals in cols.items()})


def test_map_colours_image_orientation_and_legend():
    cols, _, _ = _rows(shuffle=False)
    g = MapGrid.from_columns(cols)
    colours, scale, cats = g.colours("V_T")
    assert tuple(colours[0, 0]) == EMPTY and cats == {"empty workspace": EMPTY}
    assert tuple(colours[2, 3]) == tuple(VIRIDIS[-1].astype(int))  # the largest V_T
    img = image_of(colours, px=40)
    k = 40 // 4
    assert img.shape == (4 * k, 3 * k, 3)
    # x across (left → right), y up: the top-left pixel is (a_min, α_max), the bottom-left (a_min, α_min)
    assert tuple(img[0, 0]) == tuple(colours[0, 3]) and tuple(img[-1, 0]) == tuple(colours[0, 0])
    assert tuple(img[0, -1]) == tuple(colours[2, 3])
    html = legend_html("V_T", scale, cats)
    assert "V_T" in html and "m·rad³" in html and "empty workspace" in html
    for v, _ in scale.ticks():
        assert f">{v:.3g}<" in html
    fc, fscale, fcats = g.colours("feasibility")
    assert fscale is None and tuple(fc[0, 0]) == fcats[KCI_CLASS] and tuple(fc[1, 1]) == FEASIBLE
    fhtml = legend_html("feasibility", None, fcats, g.counts())
    assert "feasible (9)" in fhtml and f"{KCI_CLASS} (3)" in fhtml
    md = cell_markdown(g, 0, 0)
    assert "empty workspace" in md and KCI_CLASS in md and "0.02491" in md
    md = cell_markdown(g, 1, 2)
    assert f"{g.rows[1][2]['volume']:.4f}" in md and "Map cell** (2, 3) of 3×4" in md


def test_plane_turns_a_ray_into_the_cell_under_it():
    """The plane's geometry in a real viser scene: a ray from the camera through a cell's drawn centre hits
    that cell; one through the plane's margin hits nothing."""
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        picks = []
        plane = MapPlane(server.scene, lambda i, j: picks.append((i, j)))
        cols, a, al = _rows()
        g = MapGrid.from_columns(cols)
        plane.show(g, g.colours("V_T")[0], "t")
        cam = np.array([0.2, -6.6, 2.5])
        for i in range(3):
            for j in range(4):
                p = plane.to_scene(np.array([a[i]]), np.array([al[j]]))[0]
                assert plane.cell_of_ray(cam, p - cam) == (i, j)
        corner = MAP_ORIGIN + [MAP_SIZE + 0.05, 0, 0]
        assert plane.cell_of_ray(cam, corner - cam) is None
        assert plane.cell_of_ray(cam, cam - corner) is None  # pointing away
        plane.mark([{"a": a[1], "alpha": al[2]}], [{"a": 0.83, "alpha": 0.46}], (0.83, 0.46))
        # the front's and Table I's designs and the selected one's ring are on the scene, where they belong
        marks = plane._marks
        assert set(marks) == {"front", "table_i", "selected"} and marks["selected"].visible
        np.testing.assert_allclose(marks["front"].batched_positions,
                                   plane.to_scene(np.array([a[1]]), np.array([al[2]])), atol=1e-6)
        np.testing.assert_allclose(marks["selected"].position,
                                   plane.to_scene(np.array([0.83]), np.array([0.46]))[0], atol=1e-6)
        assert plane.tick_texts and "0.5" in plane.tick_texts and "1" in plane.tick_texts
    finally:
        server.stop()


def test_map_spec_and_levels(monkeypatch):
    s = MapSpec.of("default", {"kci_min": 0.1})
    js = s.job_spec(9)
    assert js == {"kind": "sweep", "n_a": 9, "n_alpha": 9, "resolution": "coarse", "preset": "default",
                  "bounds": {"a": [0.45, 1.5], "alpha": [0.0, math.pi / 2]}, "params": {"kci_min": 0.1}}
    assert MapSpec.of("default", {"kci_min": 0.1}) == s and hash(MapSpec.of()) == hash(MapSpec())
    monkeypatch.setenv("RPSP_EXPLORER_MAP_LEVELS", "4, 7")
    assert levels_from_env() == (4, 7)
    monkeypatch.setenv("RPSP_EXPLORER_MAP_LEVELS", "4,x")
    with pytest.raises(ValueError, match="RPSP_EXPLORER_MAP_LEVELS"):
        levels_from_env()
    monkeypatch.delenv("RPSP_EXPLORER_MAP_LEVELS")
    assert levels_from_env((5, 9)) == (5, 9)


# ---- the browser ---------------------------------------------------------------------------------------


def _open(browser, explorer):
    """A new page of the explorer: (page, its session, the time goto was called)."""
    pg = new_page(browser)
    before = set(explorer.sessions)
    t0 = time.time()
    pg.goto(explorer.url)
    return pg, new_session(explorer, before), t0


def _wait_map(s, timeout: float = 400):
    """Session ``s``'s map computation, once it finished every level (fails on its error)."""
    deadline = time.time() + timeout
    while time.time() < deadline and "map" not in vars(s.panels):  # the tab is built after the first frame
        time.sleep(0.3)
    while time.time() < deadline:
        comp = s.panels.map.computation
        if comp is not None and (comp.done or comp.failed):
            break
        time.sleep(0.3)
    comp = s.panels.map.computation
    assert comp is not None and comp.done and not comp.failed, comp and comp.describe()
    while time.time() < deadline and s.panels.map.drawn_grid is not comp.grid:  # its last redraw, done
        time.sleep(0.1)
    assert s.panels.map.drawn_grid is comp.grid and s.panels.map.plane.grid is comp.grid
    return comp


@pytest.fixture(scope="module")
def page(browser, explorer):
    pg, s, t0 = _open(browser, explorer)
    pg.session, pg.t0 = s, t0
    yield pg
    pg.context.close()


def _open_map_tab(page):
    # a starved renderer on a loaded 2-core machine takes long to report the tab "stable"
    page.get_by_role("tab", name="Map").click(timeout=120_000)
    time.sleep(0.3)


@pytest.mark.browser
@pytest.mark.timeout(600)
def test_map_appears_refines_and_has_a_legend(page, explorer, shots_dir):
    s = page.session
    comp = _wait_map(s)
    levels = explorer.shared.map_levels
    shown = [m for m in s.state.timings.get("map_shown", []) if m["map"] == "V_T"]
    g = comp.grid
    assert g.shape == (levels[-1], levels[-1]) and s.panels.map.plane.grid is g
    # each level's grid reached the scene, coarse first (a level may be skipped by a page opened late)
    ns = [m["n"] for m in shown]
    assert ns == sorted(ns) and ns[-1] == levels[-1]
    print(f"\n[measure] map levels {levels}: jobs {[(t['n'], round(t['job_s'], 1)) for t in comp.timings]} s; "
          f"shown on this page (s after its session was built): {[(m['n'], round(m['since_page_s'], 1)) for m in shown]}; "
          f"first shown {shown[0]['since_page_s'] + (s.panels.map._t0 - page.t0):.1f} s after page.goto")
    _open_map_tab(page)
    page.get_by_text(f"{g.shape[0]}×{g.shape[1]} shown").first.wait_for(timeout=20_000)
    scale = comp.grid.colours("V_T")[1]
    text = page.evaluate("() => document.body.innerText")
    assert "V_T (m·rad³" in text and f"{scale.lo:.4g}" in text and f"{scale.hi:.4g}" in text
    for v, _ in scale.ticks():
        assert f"{v:.3g}" in text
    # the plane's tick values are on the scene handles
    assert "0.5" in s.panels.map.plane.tick_texts and "1.5" in s.panels.map.plane.tick_texts
    page.screenshot(path=str(shots_dir / "map_01_vt.png"))
    assert not page.console_errors, page.console_errors


@pytest.mark.browser
@pytest.mark.timeout(600)
def test_clicking_the_map_selects_the_design_under_the_click(page, explorer, shots_dir):
    s = page.session
    st = s.state
    _wait_map(s)
    g = s.panels.map.plane.grid
    _open_map_tab(page)
    dx, dy = g.step()
    feasible = [(i, j) for i in range(g.shape[0]) for j in range(g.shape[1])
                if g.classes[i, j] == "feasible" and (g.xs[i], g.ys[j]) != (st.a, st.alpha)]
    empty = [(i, j) for i in range(g.shape[0]) for j in range(g.shape[1]) if g.classes[i, j] != "feasible"]
    assert feasible and empty
    for i, j in (feasible[len(feasible) // 2], empty[len(empty) // 2]):
        row = g.rows[i][j]
        t0 = time.time()
        click_cell(page, s, i, j)
        deadline = time.time() + 20
        while time.time() < deadline and (st.a, st.alpha) != (row["a"], row["alpha"]):
            time.sleep(0.05)
        print(f"\n[measure] map click → design ({i}, {j}) selected in {time.time() - t0:.2f} s (incl. 1 s camera reset)")
        # the design under the click, within one grid cell (the cell's own design)
        assert abs(st.a - g.xs[i]) <= dx / 2 + 1e-9 and abs(st.alpha - g.ys[j]) <= dy / 2 + 1e-9, (st.a, st.alpha, i, j)
        assert s.panels.map.picked[:2] == (i, j)
        head = f"Map cell ({i + 1}, {j + 1}) of {g.shape[0]}×{g.shape[1]}"
        page.get_by_text(head).first.wait_for(timeout=20_000)
        text = page.evaluate("() => document.body.innerText")
        if g.classes[i, j] == "feasible":
            assert pm(row["volume"], row.get("volume_error")) in text
            assert pm(row["gamma_pt"], row.get("gamma_pt_error")) in text
        else:
            assert "empty workspace — " + g.classes[i, j] in text
            assert (row["empty_reason"] or "")[:40] in text
        # the Design tab's inputs follow the selection
        assert s.panels.design.sl_a.value == pytest.approx(round(row["a"], 4))
    page.screenshot(path=str(shots_dir / "map_02_click.png"))
    assert not page.console_errors, page.console_errors


@pytest.mark.browser
@pytest.mark.timeout(600)
def test_feasibility_map_names_the_reasons(page, explorer, shots_dir):
    s = page.session
    comp = _wait_map(s)
    _open_map_tab(page)
    page.get_by_role("combobox", name="Map of").click()
    page.get_by_role("option", name="feasibility", exact=True).click()
    counts = comp.grid.counts()
    deadline = time.time() + 20
    text = ""
    while time.time() < deadline:
        text = page.evaluate("() => document.body.innerText")
        if all(f"{k} ({v})" in text for k, v in counts.items()):
            break
        time.sleep(0.2)
    for k, v in counts.items():
        assert f"{k} ({v})" in text, (k, v)
    assert counts.get("feasible", 0) > 0 and sum(counts.values()) == comp.grid.shape[0] * comp.grid.shape[1]
    assert any(k != "feasible" for k in counts)  # the default box holds empty designs, each with its class
    page.screenshot(path=str(shots_dir / "map_03_feasibility.png"))
    page.get_by_role("combobox", name="Map of").click()
    page.get_by_role("option", name="V_T", exact=True).click()


@pytest.mark.browser
@pytest.mark.timeout(600)
def test_a_second_browser_reuses_the_map(page, browser, explorer, api_url):
    s1 = page.session
    comp = _wait_map(s1)
    jobs_before = [j["id"] for j in httpx.get(f"{api_url}/api/v1/jobs", timeout=10).json()["jobs"]]
    assert len(comp.job_ids) == len(explorer.shared.map_levels) and set(comp.job_ids) <= set(jobs_before)
    pg2, s2, _ = _open(browser, explorer)
    try:
        comp2 = _wait_map(s2, timeout=400)
        assert comp2 is comp and s2.panels.map.plane.grid is comp.grid  # the same computation and grid
        jobs_after = [j["id"] for j in httpx.get(f"{api_url}/api/v1/jobs", timeout=10).json()["jobs"]]
        assert len(comp.job_ids) == len(explorer.shared.map_levels)
        new = [j for j in jobs_after if j not in jobs_before]
        assert not new, f"the second page started jobs {new}"
        assert not pg2.console_errors, pg2.console_errors
    finally:
        pg2.context.close()
