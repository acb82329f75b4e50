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

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]

IGNORED_CONSOLE = ("software webgl", "swiftshader", "gpu stall", "favicon", "websocket connection")


def canvas_box(page):
    """The bounding box of the largest canvas (the 3D view)."""
    best, area = None, 0.0
    for c in page.locator("canvas").all():
        b = c.bounding_box()
        if b and b["width"] * b["height"] > area:
            best, area = b, b["width"] * b["height"]
    return best


def canvas_pixels(page) -> np.ndarray:
    box = canvas_box(page)
    png = page.screenshot(clip={"x": box["x"], "y": box["y"], "width": min(box["width"], 960),
                                "height": box["height"]})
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
    ctx = browser.new_context(viewport={"width": 1400, "height": 900})
    pg = ctx.new_page()
    pg.console_errors = []

    def on_console(msg):
        if msg.type == "error" and not any(s in msg.text.lower() for s in IGNORED_CONSOLE):
            pg.console_errors.append(msg.text)
    pg.on("console", on_console)
    pg.on("pageerror", lambda exc: pg.console_errors.append(f"pageerror: {exc}"))
    pg.front_job = None
    pg.loaded = load(pg, explorer, shots_dir)
    yield pg
    ctx.close()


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
    set_slider(page, 2.6)  # h = 2.6 m: every stroke beyond s_max (2.2 m)
    page.get_by_text("INFEASIBLE").first.wait_for(timeout=15_000)
    text = pose_panel(page)
    assert "stroke_max" in text
    time.sleep(0.8)
    img = canvas_pixels(page)
    page.screenshot(path=str(shots_dir / "03_infeasible.png"))
    red_after = red_pixels(img)
    assert red_after > red_before + 300, (red_before, red_after)
    assert all(bad_legs(st.last_ik, st.model))
    reset_pose(page)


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


def _project(cam, p, w, h):
    """Screen position (px) of world point p for viser's perspective camera (vertical fov)."""
    pos, look, up = (np.asarray(x, float) for x in (cam.position, cam.look_at, cam.up_direction))
    f = look - pos
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.asarray(p, float) - pos
    x, y, z = d @ r, d @ u, d @ f
    t = math.tan(cam.fov / 2)
    return w / 2 + (x / (z * t)) * (h / 2), h / 2 - (y / (z * t)) * (h / 2)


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
