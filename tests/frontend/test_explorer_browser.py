"""The explorer in a real browser (Debian's Chromium via Playwright) against the real API.

One page (the module's ``page`` fixture: opening one takes tens of seconds) serves every test of this module,
in any order and alone: each test establishes what it needs on that page through idempotent helpers —
``ensure_front`` runs the small job from the page (once per session) and loads its front, ``show_h`` puts the
pose on a known heave, ``drop_motion`` unloads a motion — and a test that makes the pose infeasible resets it.
The page load is observed once, as the fixture opens the page (first render, Pose tab, canvas), and asserted
by the load test. Measured figures (first render, slider → scene latency) are printed, not asserted.
Screenshots go to tests/_screenshots/.
"""

from __future__ import annotations

import io
import math
import re
import threading
import time

import httpx
import numpy as np
import pytest
from PIL import Image
from rpsp_explorer.panels.pose import bad_legs

from .browser_support import canvas_box, new_page
from .browser_support import project as _project

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]


def canvas_pixels(page) -> np.ndarray:
    box = canvas_box(page)
    png = page.screenshot(clip={"x": box["x"], "y": box["y"], "width": min(box["width"], 960),
                                "height": box["height"]}, timeout=90_000)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def red_pixels(img: np.ndarray) -> int:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((r > 150) & (g < 90) & (b < 90)).sum())


def markdown_text(page, needle: str) -> str:
    """Text of the first visible element containing ``needle``."""
    loc = page.get_by_text(needle, exact=False).first
    loc.wait_for(state="visible", timeout=20_000)
    return loc.inner_text()


def pose_panel(page) -> str:
    return page.locator("div", has_text=re.compile(r"^pose q = \[")).last.inner_text()


def parse_pose(text: str) -> tuple[list[float], list[float], float | None]:
    q = [float(x) for x in re.search(r"pose q = \[([^\]]+)\]", text).group(1).split(",")]
    strokes = []
    for i in range(1, 5):
        m = re.search(rf"(?m)^\s*{i}\s+([-\d.]+|—)\s+([-\d.]+|—)", text)
        strokes.append(float(m.group(1)) if m and m.group(1) != "—" else math.nan)
    kci = re.search(r"KCI = ([-\d.e]+)", text)
    return q, strokes, float(kci.group(1)) if kci else None


def session(explorer):
    """The page's explorer session (the latest connected): ``.state`` holds its selection, ``.panels`` its tabs."""
    assert len(explorer.sessions) >= 1
    return list(explorer.sessions.values())[-1]


def slider_input(page, index: int = 0):
    """The number box beside a slider (typing there avoids the arrow keys, which viser binds to the camera)."""
    return page.get_by_role("slider").nth(index).locator(
        "xpath=ancestor::div[.//input[not(@type='hidden')]][1]//input[not(@type='hidden')]").first


def set_slider(page, value: float, index: int = 0) -> None:
    box = slider_input(page, index)
    box.fill(f"{value:g}")
    box.press("Enter")


#: true once the Pose tab shows a pose whose heave (m) starts with the argument (3 decimals)
POSE_AT = ("t => [...document.querySelectorAll('div')].some(d => d.innerText && "
           "d.innerText.startsWith('pose q = [' + t))")


def show_h(page, h: float) -> None:
    """Set the pose's heave to ``h`` (m) with the h slider; wait until the Pose tab shows it."""
    set_slider(page, h)
    page.wait_for_function(POSE_AT, arg=f"{h:.3f}", timeout=15_000)


def fill_inputs(page, pairs) -> None:
    """Type each (label, value) into the number box of that label and send it (Enter)."""
    for label, value in pairs:
        inp = page.get_by_label(label, exact=True)
        inp.fill(value)
        inp.press("Enter")


JOB_RE = r"job\s+([0-9a-zA-Z_-]+)\s*:\s*(succeeded|failed|cancelled) — progress: (\d+) %"


def run_job_and_wait(page, timeout_ms: int = 150_000) -> tuple[float, str]:
    """Click 'Run job' and wait until the panel reports a terminal state of the *new* job; it must be
    'succeeded' at 100 %. Returns the wall time (s) and the job's id."""
    old = re.search(JOB_RE, page.evaluate("() => document.body.innerText"))
    old_id = old.group(1) if old else ""
    t0 = time.perf_counter()
    page.get_by_role("button", name="Run job").click()
    page.wait_for_function(
        """([re, old]) => { const m = new RegExp(re).exec(document.body.innerText);
                            return m !== null && m[1] !== old; }""", arg=[JOB_RE, old_id], timeout=timeout_ms)
    wall = time.perf_counter() - t0
    m = re.search(JOB_RE, page.evaluate("() => document.body.innerText"))
    assert m.group(2) == "succeeded" and m.group(3) == "100", m.group(0)
    return wall, m.group(1)


def open_tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()
    time.sleep(0.3)


def load(page, explorer, shots_dir) -> dict:
    """Open the explorer and observe the page as it loads: the time from ``goto`` to a non-blank 3D canvas
    (s; None if it stayed blank for 30 s), the Pose tab's text and the canvas a second later (screenshot
    01_loaded.png). Then let the session finish its start-up (Table I evaluated): every test starts on a
    loaded page."""
    t0 = time.perf_counter()
    page.goto(explorer.url)
    page.wait_for_selector("canvas", timeout=30_000)
    first_render = None
    while time.perf_counter() - t0 < 30:
        if canvas_pixels(page).std() > 12:
            first_render = time.perf_counter() - t0
            break
        time.sleep(0.1)
    open_tab(page, "Pose")
    text = markdown_text(page, "pose q = [")
    time.sleep(1.0)
    img = canvas_pixels(page)
    page.screenshot(path=str(shots_dir / "01_loaded.png"))
    st = session(explorer).state
    deadline = time.time() + 120
    while time.time() < deadline and not st.table_i:
        time.sleep(0.2)
    return {"first_render_s": first_render, "pose_text": text, "canvas": img}


@pytest.fixture(scope="module")
def page(browser, explorer, shots_dir):
    """The module's one page, loaded (``page.loaded``: what :func:`load` saw), console errors collected in
    ``page.console_errors``; ``page.front_job`` is :func:`ensure_front`'s record once it ran."""
    pg = new_page(browser)
    pg.front_job = None
    pg.loaded = load(pg, explorer, shots_dir)
    yield pg
    pg.context.close()


#: the small optimise job the front tests start from the page (mogeo, coarse, seed 0 as the panel has them;
#: the panel's default bounds, which the sweep test narrows)
SMALL_JOB = (("Population", "6"), ("Iterations", "2"), ("a from (m)", "0.45"), ("a to (m)", "1.5"),
             ("α from (rad)", "0"), ("α to (rad)", "1.5708"))


def ensure_front(page, explorer, shots_dir) -> dict:
    """The small job (``SMALL_JOB``) run from the page to 100 % and its front loaded into the page's session.
    The first call per session runs it (and checks the progress bar at 100 % and its front shown, screenshot
    04_job_done.png); later calls return that record: {session, job_id, wall_s, ran_now}."""
    s = session(explorer)
    rec = page.front_job
    if rec is not None and rec["session"] is s:
        return dict(rec, ran_now=False)
    open_tab(page, "Jobs")
    if s.panels.jobs.dd_algo.value != "mogeo":  # the sweep test leaves "sweep"
        page.get_by_role("combobox", name="Algorithm").click()
        page.get_by_role("option", name="mogeo", exact=True).click()
    fill_inputs(page, SMALL_JOB)
    wall, job_id = run_job_and_wait(page)
    bar = page.get_by_role("progressbar").first
    if bar.count():
        assert float(bar.get_attribute("aria-valuenow") or 100) == pytest.approx(100, abs=0.5)
    page.screenshot(path=str(shots_dir / "04_job_done.png"))
    # the front of the finished job is loaded into this session (not a front shown before it)
    st = s.state
    deadline = time.time() + 20
    while time.time() < deadline and not (st.front and job_id[:8] in st.front_title):
        time.sleep(0.2)
    assert st.front and job_id[:8] in st.front_title, f"the finished job's front was not loaded ({st.front_title})"
    page.front_job = {"session": s, "job_id": job_id, "wall_s": wall}
    return dict(page.front_job, ran_now=True)


def drop_motion(s) -> None:
    """No motion loaded in session ``s``: if one is, select the design again (a design selection drops the
    motion, which belonged to the previous model)."""
    st = s.state
    if st.motion is not None:
        s.set_design(st.a, st.alpha, st.selected_eval)
    assert st.motion is None


def test_page_loads_renders_and_has_no_console_errors(page):
    seen = page.loaded
    assert seen["first_render_s"] is not None, "the 3D canvas stayed blank for 30 s"
    print(f"\n[measure] first render (page.goto → non-blank 3D canvas): {seen['first_render_s']:.2f} s")
    assert "feasible" in seen["pose_text"]
    img = seen["canvas"]
    assert img.std() > 20, f"3D canvas nearly uniform (std {img.std():.1f})"
    # the manipulator is drawn: its cylinders' blue is on screen
    blue = ((img[..., 2] > 150) & (img[..., 0] < 90)).sum()
    assert blue > 200, f"no leg cylinders visible ({blue} blue pixels)"
    assert page.console_errors == [], page.console_errors


def test_h_slider_updates_strokes_to_the_endpoint_values(page, explorer, api_url, shots_dir):
    open_tab(page, "Pose")
    show_h(page, 1.95)  # the initial heave, on the slider's 5 mm grid (a reset pose's need not be)
    before = pose_panel(page)
    q0, s0, _ = parse_pose(before)
    target = round(q0[0] + 0.03, 3)
    t0 = time.perf_counter()
    show_h(page, target)
    latency = time.perf_counter() - t0
    print(f"\n[measure] h slider moved → updated strokes on the page: {latency * 1000:.0f} ms")
    # slider → scene: the first screenshot of the canvas that differs from the one before the move
    img0 = canvas_pixels(page)
    t0 = time.perf_counter()
    set_slider(page, round(target + 0.05, 3))
    while time.perf_counter() - t0 < 15 and np.abs(canvas_pixels(page) - img0).mean() < 0.05:
        pass
    print(f"[measure] h slider moved → changed 3D canvas (screenshot polling, ~0.3 s resolution): "
          f"{(time.perf_counter() - t0) * 1000:.0f} ms")
    show_h(page, target)
    lat = session(explorer).state.timings["pose_latency_s"]
    print(f"[measure] server side: API call + scene update per pose, median {np.median(lat) * 1000:.0f} ms "
          f"over {len(lat)} updates")
    q, strokes, kci = parse_pose(pose_panel(page))
    assert abs(q[0] - target) < 1e-9 and strokes != s0
    s = session(explorer)
    resp = httpx.post(f"{api_url}/api/v1/kinematics/inverse",
                      json={"design": s.state.design(), "poses": [q]}, timeout=30).json()
    np.testing.assert_allclose(strokes, resp["strokes"][0], atol=6e-5)
    assert kci == pytest.approx(resp["kci"][0], abs=6e-5)
    page.screenshot(path=str(shots_dir / "02_h_slider.png"))


def reset_pose(page) -> None:
    page.get_by_role("button", name="Reset pose").click()
    page.wait_for_function("() => !document.body.innerText.includes('INFEASIBLE')", timeout=15_000)


def test_infeasible_pose_turns_legs_red_and_names_the_constraint(page, explorer, shots_dir):
    open_tab(page, "Pose")
    st = session(explorer).state
    if "INFEASIBLE" in pose_panel(page) or any(bad_legs(st.last_ik, st.model)):
        reset_pose(page)  # no red leg before
    red_before = red_pixels(canvas_pixels(page))
    s = session(explorer)
    h_max = float(s.panels.pose.sl_h.max)  # the design's feasible h range + a margin
    assert h_max < 2.6, "the h slider should span the design's h range, not 1-3 m"
    # h = 2.6 m typed: beyond the slider, so announced and set to its top end, where every stroke is
    # beyond s_max (2.2 m)
    set_slider(page, 2.6)
    page.get_by_text(re.compile(r"h \(m\) = 2\.6 is outside its range")).first.wait_for(timeout=15_000)
    page.get_by_text("INFEASIBLE").first.wait_for(timeout=15_000)
    page.wait_for_function(POSE_AT, arg=f"{h_max:.3f}", timeout=15_000)
    text = pose_panel(page)
    assert "stroke_max" in text
    # the red legs are drawn whole along A_i -> B_i, and the page says why
    assert "Legs out of their limits" in text and "> s_max" in text
    assert all(h.visible for h in s.view.why) and not any(h.visible for h in s.view.pis)
    time.sleep(0.8)
    img = canvas_pixels(page)
    page.screenshot(path=str(shots_dir / "03_infeasible.png"))
    red_after = red_pixels(img)
    assert red_after > red_before + 300, (red_before, red_after)
    assert all(bad_legs(st.last_ik, st.model))
    reset_pose(page)
    assert not any(h.visible for h in s.view.why) and all(h.visible for h in s.view.pis)


def test_job_started_from_the_page_reaches_100_percent(page, explorer, shots_dir):
    """The job's checks (succeeded at 100 %, progress bar, its front loaded) are ensure_front's, made right
    after the job, in whichever test first needed it."""
    job = ensure_front(page, explorer, shots_dir)
    print(f"\n[measure] mogeo 6x2 coarse job from the page: {job['wall_s']:.1f} s to 100 %"
          + ("" if job["ran_now"] else " (run by an earlier test on this page)"))
    assert session(explorer).state.front, "the finished job's front was not loaded"


def test_selecting_a_front_design_changes_the_manipulator(page, explorer, shots_dir):
    ensure_front(page, explorer, shots_dir)
    s = session(explorer)
    st = s.state
    if (st.a, st.alpha) == (0.99, 0.70):  # the design this test selects must not be selected already
        s.set_design(0.83, 0.46)
    open_tab(page, "Design")
    before_img = canvas_pixels(page)
    before = (st.a, st.alpha)
    page.get_by_role("combobox", name="Front design").click()
    opts = page.get_by_role("option", name=re.compile(r"^Table I mopso_2"))
    opts.first.click()
    deadline = time.time() + 15
    while time.time() < deadline and (st.a, st.alpha) == before:
        time.sleep(0.1)
    assert (st.a, st.alpha) == (0.99, 0.70)
    open_tab(page, "Pose")
    page.wait_for_function("() => document.body.innerText.includes('design a=0.990, α=0.700')", timeout=15_000)
    time.sleep(0.8)
    after_img = canvas_pixels(page)
    page.screenshot(path=str(shots_dir / "05_front_selected.png"))
    assert np.abs(after_img - before_img).mean() > 0.5

    # a front point of the job, through the dropdown
    open_tab(page, "Design")
    page.get_by_role("combobox", name="Front design").click()
    page.get_by_role("option", name=re.compile(r"^#1:")).first.click()
    p0 = st.front[0]
    deadline = time.time() + 15
    while time.time() < deadline and (st.a, st.alpha) != (p0["a"], p0["alpha"]):
        time.sleep(0.1)
    assert (st.a, st.alpha) == (p0["a"], p0["alpha"])


def test_clicking_a_sphere_of_the_3d_front_selects_that_design(page, explorer, shots_dir):
    ensure_front(page, explorer, shots_dir)
    s = session(explorer)
    st = s.state
    # pick a front point different from the selected design
    k = next((i for i, p in enumerate(st.front) if (p["a"], p["alpha"]) != (st.a, st.alpha)), None)
    if k is None:
        s.set_design(0.99, 0.70)
        k = 0
    target = st.front[k]
    from rpsp_explorer.session import CAMERA, CAMERA_FOV
    cam = s.client.camera
    cam.position, cam.look_at, cam.up_direction = CAMERA
    cam.fov = CAMERA_FOV
    time.sleep(1.0)
    pos = s.front3d.to_scene(np.array([target["inv_volume"]]), np.array([target["gamma_pt"]]))[0]
    box = canvas_box(page)
    x, y = _project(s.client.camera, pos, box["width"], box["height"])
    page.mouse.click(box["x"] + x, box["y"] + y)
    deadline = time.time() + 10
    while time.time() < deadline and (st.a, st.alpha) != (target["a"], target["alpha"]):
        time.sleep(0.1)
    page.screenshot(path=str(shots_dir / "06_front_click.png"))
    assert (st.a, st.alpha) == (target["a"], target["alpha"]), "clicking the front sphere did not select it"


def test_a_failing_click_shows_its_error(page, explorer):
    """Work behind a click runs on the session's executor: its exception reaches the page."""
    drop_motion(session(explorer))
    open_tab(page, "Motion")
    page.get_by_role("combobox", name="Trajectory").click()
    page.get_by_role("option", name="uploaded CSV").click()
    page.get_by_role("button", name="Load motion").click()  # nothing uploaded
    page.get_by_text("Error: ValueError: no CSV uploaded yet").first.wait_for(timeout=15_000)
    assert session(explorer).state.motion is None
    page.get_by_role("combobox", name="Trajectory").click()
    page.get_by_role("option", name="paper (eq. 98)").click()


def test_motion_loads_forces_and_plays(page, explorer, shots_dir):
    s = session(explorer)
    drop_motion(s)
    open_tab(page, "Motion")
    if s.panels.motion.dd_traj.value != "paper (eq. 98)":
        page.get_by_role("combobox", name="Trajectory").click()
        page.get_by_role("option", name="paper (eq. 98)").click()
    page.get_by_role("button", name="Load motion").click()
    page.get_by_text(re.compile(r"samples over")).first.wait_for(timeout=60_000)
    deadline = time.time() + 60  # the text stays on the page after a motion is dropped: wait for this one
    while time.time() < deadline and s.state.motion is None:
        time.sleep(0.1)
    assert s.state.motion is not None and len(s.state.motion["t"]) == 120
    summary = markdown_text(page, "samples over")
    # violations as time intervals ("stroke_min violated over 0.00–6.28 s"), not sample counts
    assert re.search(r"violations: (none|\w+ violated over -?[\d.]+–-?[\d.]+)", summary), summary
    assert "samples)" not in summary
    page.get_by_role("button", name="Play").click()
    time.sleep(1.5)
    page.get_by_role("button", name="Pause").click()
    assert float(s.panels.motion.sl_t.value) > 0
    page.screenshot(path=str(shots_dir / "07_motion.png"))
    assert page.console_errors == [], page.console_errors


def test_sweep_overlay_workspace_slice_and_compare(page, explorer, shots_dir):
    s = session(explorer)
    st = s.state
    open_tab(page, "Jobs")
    page.get_by_role("combobox", name="Algorithm").click()
    page.get_by_role("option", name="sweep").click()
    for label, value in (("Sweep n_a", "3"), ("Sweep n_α", "3"), ("a from (m)", "0.75"), ("a to (m)", "0.95"),
                         ("α from (rad)", "0.4"), ("α to (rad)", "0.7")):
        inp = page.get_by_label(label, exact=True)
        inp.fill(value)
        inp.press("Enter")
    run_job_and_wait(page)
    deadline = time.time() + 20
    while time.time() < deadline and not (st.sweep_front and "sweep" in st.front_title):
        time.sleep(0.2)
    assert st.sweep_front, f"the sweep's exact front was not loaded ({st.front_title})"

    open_tab(page, "Workspace")
    page.get_by_label("Grid per angle", exact=True).fill("7")
    page.get_by_label("Grid per angle", exact=True).press("Enter")
    page.get_by_role("button", name="Compute slice").click()
    page.get_by_text(re.compile(r"feasible of \d+ grid poses")).first.wait_for(timeout=30_000)
    assert s.cloud.cloud is not None or "0 feasible" in page.content()

    open_tab(page, "Compare")
    page.get_by_role("combobox", name="Compare with").click()
    page.get_by_role("option", name=re.compile(r"^Table I mogeo_2")).first.click()
    page.get_by_role("button", name="Compare", exact=True).click()
    page.get_by_text("compared (magenta)").first.wait_for(timeout=60_000)
    assert st.compare_eval is not None and (st.compare_eval["a"], st.compare_eval["alpha"]) == (0.96, 0.69)
    assert s.front3d.marks["compare"].visible
    page.screenshot(path=str(shots_dir / "08_compare.png"))
    assert page.console_errors == [], page.console_errors


def test_a_closed_page_shuts_its_session_down(page, browser, explorer):
    """A second page gets its own session; closing it closes that session: its executor refuses work and
    none of its threads (pose, timer, executor workers) survives. The first page's session is untouched."""
    first = session(explorer)
    before = set(explorer.sessions)
    ctx = browser.new_context(viewport={"width": 1000, "height": 700})
    pg = ctx.new_page()
    pg.goto(explorer.url)
    deadline = time.time() + 30
    while time.time() < deadline and not set(explorer.sessions) - before:
        time.sleep(0.1)
    (cid,) = set(explorer.sessions) - before
    s = explorer.sessions[cid]
    assert s is not first and s.state is not first.state and s.state.executor is not first.state.executor
    pg.get_by_text("API ").first.wait_for(timeout=60_000)  # its start-up ran on its own executor
    ctx.close()
    deadline = time.time() + 15
    while time.time() < deadline and cid in explorer.sessions:
        time.sleep(0.1)
    assert cid not in explorer.sessions and s.state.closed
    assert s.state.run(lambda: None) is None
    with pytest.raises(RuntimeError, match="after shutdown"):
        s.state.executor.submit(lambda: None)
    mine = re.compile(rf"^explorer-{re.escape(s.state.name)}([_-]|$)")
    deadline = time.time() + 15
    while time.time() < deadline and any(mine.match(t.name) for t in threading.enumerate()):
        time.sleep(0.1)
    assert not [t.name for t in threading.enumerate() if mine.match(t.name)]
    assert session(explorer) is first and not first.state.closed
    assert first.state.run(lambda: 1).result(timeout=10) == 1


# ---- the explorer as a design instrument (issue 15) --------------------------------------------------------
def design_numbers(page) -> tuple[str, str]:
    """(the V_T cell, the resolution marker) of the Design tab's evaluation table, as the page shows them."""
    got = page.evaluate("""() => {
        const t = [...document.querySelectorAll('table')].find(t => t.innerText.includes('feasible pts')
                                                                    && t.innerText.includes('V_T'));
        if (!t) return null;
        const td = t.querySelector('tbody td');
        const m = /Selected design[^\\n]*\\((coarse…|coarse|standard|fine)\\)/.exec(document.body.innerText);
        return [td ? td.innerText.trim() : '', m ? m[1] : ''];
    }""")
    return tuple(got) if got else ("", "")


@pytest.mark.timeout(600)  # the first test of a run also waits for the API and the page
def test_dragging_the_a_slider_redraws_and_updates_the_numbers(page, explorer, api_url, shots_dir):
    """Live design: dragging a redraws the machine on every move, V_T follows at coarse (one request at a
    time, the newest value), and refines to standard once the slider rests, marked on the page."""
    s = session(explorer)
    st = s.state
    drop_motion(s)
    if (st.a, st.alpha) != (0.83, 0.46):
        s.set_design(0.83, 0.46)
    open_tab(page, "Design")
    page.wait_for_function("() => document.body.innerText.includes('Selected design a = 0.8300')", timeout=60_000)
    v0, _ = design_numbers(page)
    assert v0, "no V_T on the page"
    thumb = page.get_by_role("slider").first  # a (m): the Design tab's first slider
    box = thumb.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    evals0 = len(st.timings.get("live_eval_s", []))
    rebuilt = []
    orig = s.view.rebuild
    s.view.rebuild = lambda m: (rebuilt.append(m.a), orig(m))[1]
    try:
        page.mouse.move(x, y)
        page.mouse.down()
        t0 = time.perf_counter()
        first_change = None
        seen = {v0}
        for k in range(1, 16):  # 15 moves of 3 px, ~50 ms apart
            page.mouse.move(x + 3 * k, y)
            time.sleep(0.05)
            v, _ = design_numbers(page)
            if v and v not in seen:
                seen.add(v)
                first_change = first_change or time.perf_counter() - t0
        t_up = time.perf_counter()
        page.mouse.up()
    finally:
        s.view.rebuild = orig
    a_end = st.a
    assert a_end > 0.83 and len(rebuilt) >= 3, (a_end, rebuilt)  # the machine was redrawn move after move
    assert s.view.model.a == a_end
    # V_T changes on the page (at coarse, marked "coarse…"), then refines to standard at rest
    page.wait_for_function("v0 => { const t = [...document.querySelectorAll('table')].find(t => "
                           "t.innerText.includes('feasible pts')); return t && t.querySelector('tbody td')"
                           ".innerText.trim() !== v0; }", arg=v0, timeout=60_000)
    first_change = first_change or time.perf_counter() - t0
    page.wait_for_function("a => document.body.innerText.includes('Selected design a = ' + a) && "
                           "document.body.innerText.includes('(standard)')", arg=f"{a_end:.4f}", timeout=90_000)
    refined = time.perf_counter() - t_up
    v_std, marker = design_numbers(page)
    assert marker == "standard" and v_std != v0
    n_evals = len(st.timings.get("live_eval_s", [])) - evals0
    lat = st.timings.get("live_eval_s", [])[evals0:]
    print(f"\n[measure] a slider dragged (15 moves in {t_up - t0:.2f} s) → first changed V_T on the page: "
          f"{first_change * 1000:.0f} ms; {n_evals} coarse evaluations sent for {len(rebuilt)} redraws "
          f"(API coarse round trip median {np.median(lat) * 1000 if lat else float('nan'):.0f} ms); "
          f"slider released → standard numbers on the page: {refined * 1000:.0f} ms")
    assert s.panels.design.live.in_flight_max == 1  # never two evaluations at once
    assert 1 <= n_evals <= len(rebuilt)  # coalesced: at most one per move, usually far fewer
    # the page's V_T is the API's at standard for the design the slider rests on
    ev = httpx.post(f"{api_url}/api/v1/designs/evaluate", json={"design": st.design(), "resolution": "standard"},
                    timeout=120).json()
    assert float(v_std.split("±")[0]) == pytest.approx(ev["volume"], abs=6e-5)
    if ev.get("volume_error") is not None:
        assert "±" in v_std
    page.screenshot(path=str(shots_dir / "09_live_design.png"))
    s.set_design(0.83, 0.46)  # back to the design the other tests start from
    page.wait_for_function("() => document.body.innerText.includes('Selected design a = 0.8300')", timeout=60_000)
    assert page.console_errors == [], page.console_errors


@pytest.mark.timeout(600)  # the first test of a run also waits for the API and the page
def test_first_look_ticks_labels_and_accessible_boxes(page, explorer, shots_dir):
    """What a first look shows: the 3D front has tick values, Table I labels do not overlap, the Jobs tab shows
    only the inputs the chosen job uses, and every number box has an accessible label."""
    ensure_front(page, explorer, shots_dir)
    s = session(explorer)
    open_tab(page, "Design")
    ticks = s.front3d.tick_texts
    assert len(ticks) >= 4, ticks  # at least two values on each axis, drawn as scene labels
    assert [h.text for h in s.front3d._ticks] == ticks
    # Table I labels of the Pareto plot (SVG text): mogeo_1 and mopso_1 are nearly one point; no overlap
    page.locator("svg text", has_text="mogeo_1").first.wait_for(timeout=60_000)
    boxes = {}
    for name in ("mogeo_1", "mopso_1", "mogeo_2", "mopso_2", "non_optimal"):
        loc = page.locator("svg text", has_text=name)
        if loc.count():
            boxes[name] = loc.first.bounding_box()

    def overlap(p, q):
        return p["x"] < q["x"] + q["width"] and q["x"] < p["x"] + p["width"] and \
            p["y"] < q["y"] + q["height"] and q["y"] < p["y"] + p["height"]
    names = list(boxes)
    clashes = [(m, n) for i, m in enumerate(names) for n in names[i + 1:] if overlap(boxes[m], boxes[n])]
    assert len(boxes) >= 4 and clashes == [], (boxes, clashes)
    # the Jobs tab: sweep inputs only for a sweep, optimiser inputs only for an optimiser
    open_tab(page, "Jobs")
    if s.panels.jobs.dd_algo.value == "sweep":
        page.get_by_role("combobox", name="Algorithm").click()
        page.get_by_role("option", name="mogeo", exact=True).click()
    page.get_by_label("Population", exact=True).wait_for(timeout=15_000)
    assert page.get_by_label("Sweep n_a", exact=True).count() == 0
    assert page.get_by_label("custom n_h", exact=True).count() == 0
    # every input box of every tab: a <label> or aria-label (the slider's own companion box excepted: viser
    # renders none for it; reported, not fixable from Python)
    unlabelled, slider_boxes = [], 0
    for tab in ("Design", "Jobs", "Pose", "Motion", "Workspace", "Compare"):
        open_tab(page, tab)
        found = page.evaluate("""() => [...document.querySelectorAll('input:not([type=hidden])')]
            .filter(i => i.offsetParent !== null && i.type !== 'checkbox' && !i.closest('[role=dialog]')
                         && !i.value.startsWith('ws://'))
            .map(i => ({label: (i.labels && i.labels.length ? i.labels[0].innerText : '') ||
                               i.getAttribute('aria-label') || '',
                        slider: [1, 2, 3, 4].some(k => { let e = i; for (let j = 0; j < k; j++) e = e.parentElement;
                            return e.querySelector('[role=slider]') !== null &&
                                   e.querySelectorAll('input:not([type=hidden])').length === 1; })}))""")
        slider_boxes += sum(1 for f in found if f["slider"] and not f["label"])
        unlabelled += [tab for f in found if not f["slider"] and not f["label"]]
    print(f"\n[note] slider companion boxes without an accessible label (viser 1.1.1): {slider_boxes}")
    assert unlabelled == [], unlabelled
    open_tab(page, "Design")
