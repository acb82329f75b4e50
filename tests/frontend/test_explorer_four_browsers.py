"""Four browsers on one explorer at once (issue 15): one drags the a slider, one runs a job, one plays the motion,
one computes a workspace slice — concurrently, in four contexts of one Chromium (Debian's, via Playwright's
async API: one event loop drives the four pages, in a thread of its own so it never meets the sync API of the
other browser tests). Then each page must show its own state and none of the others': the dragged a only on
page 1 (its slider and its numbers), the job's front shown only on page 2 (the job list is shared, so page 3
lists it after "Refresh jobs"; what it then shows is its own default), the motion only on page 3 (nobody
else's manipulator moved while it played), the slice only in page 4's scene — checked on the pages where
the page can tell, and on the explorer's sessions (``handle.sessions``) where only the server can. No
console errors on any page. Figures (load and scenario times) are printed, not asserted.
"""

from __future__ import annotations

import asyncio
import contextlib
import re
import threading
import time

import numpy as np
import pytest
from rpsp_explorer.drawing import frames
from rpsp_explorer.testing import CHROMIUM, CHROMIUM_ARGS

from .browser_support import IGNORED_CONSOLE

pytestmark = [pytest.mark.browser, pytest.mark.timeout(900)]  # the first test of a run waits for the API too

VIEWPORT = {"width": 1000, "height": 720}
#: generous waits (ms, s): four software-rendered pages on a loaded 2-core machine
WAIT_MS = 150_000
WAIT_S = WAIT_MS / 1000
ROLES = ("drag", "job", "motion", "slice")

JOB_RE = r"job\s+([0-9a-zA-Z_-]+)\s*:\s*(queued|running|succeeded|failed|cancelled) — progress: (\d+) %"
#: the motion's current time as page 3 shows it ("t = 0.526 s — F = [...]")
MOTION_T_RE = r"t = (-?[\d.]+) s — F = \["
#: the first V_T cell of the Design tab's evaluation table ('' while there is none)
VT_CELL = """() => { const t = [...document.querySelectorAll('table')].find(t => t.innerText.includes('feasible pts')
                                                                     && t.innerText.includes('V_T'));
                     const td = t && t.querySelector('tbody td'); return td ? td.innerText.trim() : ''; }"""


class Tab:
    """One browser context's page, its explorer session and what it saw."""

    def __init__(self, role: str, ctx, page):
        self.role, self.ctx, self.page = role, ctx, page
        self.sid = None
        self.session = None
        self.errors: list[str] = []
        self.seen: dict = {}

    @property
    def state(self):
        return self.session.state


async def until(fn, timeout_s: float, what: str, poll_s: float = 0.1):
    """``fn()``'s first truthy value within ``timeout_s`` (a server-side condition; the pages' own conditions
    are waited for with Playwright's waits)."""
    deadline = time.monotonic() + timeout_s
    while True:
        v = fn()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        await asyncio.sleep(poll_s)


async def open_tab(page, name: str) -> None:
    tab = page.get_by_role("tab", name=name)
    await tab.click(timeout=WAIT_MS)
    await page.wait_for_function("n => [...document.querySelectorAll('[role=tab]')].some(t => "
                                 "t.innerText.trim() === n && t.getAttribute('aria-selected') === 'true')",
                                 arg=name, timeout=WAIT_MS)


async def body(page) -> str:
    return await page.evaluate("() => document.body.innerText")


async def open_page(browser, explorer, role: str, taken: set) -> Tab:
    """A new context's page on the explorer, console errors collected, matched to the session it opened (the
    pages are opened one after another, so the one new session is this page's)."""
    ctx = await browser.new_context(viewport=VIEWPORT)
    page = await ctx.new_page()
    tab = Tab(role, ctx, page)

    def on_console(msg):
        if msg.type == "error" and not any(s in msg.text.lower() for s in IGNORED_CONSOLE):
            tab.errors.append(msg.text)
    page.on("console", on_console)
    page.on("pageerror", lambda exc: tab.errors.append(f"pageerror: {exc}"))
    before = set(explorer.sessions) | taken
    await page.goto(explorer.url, timeout=WAIT_MS)
    (tab.sid,) = await until(lambda: list(set(explorer.sessions) - before)[:1], WAIT_S,  # client ids start at 0
                             f"the session of page {role}")
    taken.add(tab.sid)
    tab.session = explorer.sessions[tab.sid]
    return tab


async def wait_loaded(tab: Tab, t0: float) -> None:
    """The page has its tabs, the API's status line, Table I evaluated and the initial design's numbers
    (``seen["loaded_s"]``: when, from ``t0``)."""
    page, st = tab.page, tab.state
    await page.get_by_role("tab", name="Workspace").wait_for(timeout=WAIT_MS)
    await page.get_by_text("API ").first.wait_for(timeout=WAIT_MS)
    await until(lambda: st.table_i, WAIT_S, f"Table I on page {tab.role}")
    await page.wait_for_function("() => document.body.innerText.includes('Selected design a = 0.8300')",
                                 timeout=WAIT_MS)
    await page.wait_for_function(VT_CELL, timeout=WAIT_MS)
    tab.seen["loaded_s"] = time.perf_counter() - t0


# ---- the four scenarios --------------------------------------------------------------------------------------
async def drag_a(tab: Tab, explorer) -> None:
    """Page 1: the a slider dragged with the mouse (10 moves of 2 px); V_T changes on the page, then shows the
    standard numbers of the design the slider rests on."""
    page, st = tab.page, tab.state
    t0 = time.perf_counter()
    v0 = await page.evaluate(VT_CELL)
    thumb = page.get_by_role("slider").first  # a (m): the Design tab's first slider
    await thumb.scroll_into_view_if_needed(timeout=WAIT_MS)
    box = await thumb.bounding_box(timeout=WAIT_MS)
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    await page.mouse.move(x, y)
    await page.mouse.down()
    for k in range(1, 11):
        await page.mouse.move(x + 2 * k, y)
    await page.mouse.up()
    a_page = float(await thumb.get_attribute("aria-valuenow"))
    assert a_page > 0.83, a_page
    await until(lambda: abs(st.a - a_page) < 1e-9, WAIT_S, f"the session's a to reach the page's {a_page}")
    await page.wait_for_function(f"v0 => ({VT_CELL})() !== v0", arg=v0, timeout=WAIT_MS)
    await page.wait_for_function("a => document.body.innerText.includes('Selected design a = ' + a) && "
                                 "/Selected design[^\\n]*\\(standard\\)/.test(document.body.innerText)",
                                 arg=f"{a_page:.4f}", timeout=WAIT_MS)
    v_std = await page.evaluate(VT_CELL)
    ev = await asyncio.to_thread(explorer.shared.evaluate, st.design(), "standard")
    assert float(v_std.split("±")[0]) == pytest.approx(ev["volume"], abs=6e-5)
    tab.seen.update(a=a_page, v0=v0, v=v_std, wall_s=time.perf_counter() - t0)


async def run_job(tab: Tab, explorer) -> None:
    """Page 2: a mogeo job (population 6, 2 iterations, coarse) from the Jobs tab; its progress on the page up
    to "succeeded — progress: 100 %", and its front shown on the Design tab."""
    page, s = tab.page, tab.session
    t0 = time.perf_counter()
    await open_tab(page, "Jobs")
    for label, value in (("Population", "6"), ("Iterations", "2")):
        box = page.get_by_label(label, exact=True)
        await box.fill(value)
        await box.press("Enter")
    await until(lambda: (int(s.panels.jobs.num_pop.value), int(s.panels.jobs.num_iter.value)) == (6, 2),
                WAIT_S, "the job's inputs on the server")
    await page.get_by_role("button", name="Run job").click(timeout=WAIT_MS)
    # every progress line the page shows, until a terminal one (polled in the page, every 100 ms)
    seen = await page.wait_for_function(
        """re => { const m = new RegExp(re).exec(document.body.innerText); if (!m) return false;
                   const w = window.__rpsp_progress = window.__rpsp_progress || [];
                   const v = m[1] + ' ' + m[2] + ' ' + m[3];
                   if (w[w.length - 1] !== v) w.push(v);
                   return ['succeeded', 'failed', 'cancelled'].includes(m[2]) ? w : false; }""",
        arg=JOB_RE, polling=100, timeout=WAIT_MS)
    lines = [v.split(" ") for v in await seen.json_value()]
    job_id, status, pct = lines[-1]
    assert status == "succeeded" and pct == "100", lines
    assert {ln[0] for ln in lines} == {job_id}
    pcts = [int(ln[2]) for ln in lines]
    assert pcts == sorted(pcts), lines  # progress never goes back
    assert float(s.panels.jobs.progress.value) == pytest.approx(100.0)
    await until(lambda: s.state.front and job_id[:8] in s.state.front_title, WAIT_S, "the job's front loaded")
    await open_tab(page, "Design")
    combo = page.get_by_role("combobox", name="Front of job")
    await page.wait_for_function("id => [...document.querySelectorAll('input')].some(i => i.value.includes(id))",
                                 arg=f"[{job_id[:8]}]", timeout=WAIT_MS)
    assert f"[{job_id[:8]}]" in await combo.input_value()
    # the front's designs are listed in the page's "Front design" dropdown
    n = len(s.state.front)
    await page.get_by_role("combobox", name="Front design").click(timeout=WAIT_MS)
    await page.get_by_role("option", name=re.compile(rf"^#{n}: a=")).first.wait_for(timeout=WAIT_MS)
    await page.keyboard.press("Escape")
    tab.seen.update(job_id=job_id, progress=lines, n_front=n, wall_s=time.perf_counter() - t0)


async def play_motion(tab: Tab, others: list[Tab]) -> None:
    """Page 3: the paper trajectory loaded and played; the time on the page advances (twice), then Pause.
    While it plays, every other page's manipulator stays at its own pose."""
    page, s = tab.page, tab.session
    t0 = time.perf_counter()
    await open_tab(page, "Motion")
    await page.get_by_role("button", name="Load motion").click(timeout=WAIT_MS)
    await page.get_by_text(re.compile(r"\d+ samples over")).first.wait_for(timeout=WAIT_MS)
    await until(lambda: s.state.motion is not None, WAIT_S, "the motion in page 3's session")
    assert len(s.state.motion["t"]) == 120
    await page.get_by_role("button", name="Play").click(timeout=WAIT_MS)
    times = []
    for _ in range(2):  # the shown time goes past 0, then past that
        h = await page.wait_for_function(
            """([re, t]) => { const m = new RegExp(re).exec(document.body.innerText);
                              return m !== null && parseFloat(m[1]) > t ? parseFloat(m[1]) : false; }""",
            arg=[MOTION_T_RE, times[-1] if times else 0.0], polling=100, timeout=WAIT_MS)
        times.append(await h.json_value())
        # meanwhile, the others' machines are where their own poses put them
        for o in others:
            assert_at_own_pose(o)
    await page.get_by_role("button", name="Pause").click(timeout=WAIT_MS)
    await until(lambda: not s.panels.motion.playing, WAIT_S, "the playback to stop")
    await page.get_by_role("button", name="Play").wait_for(timeout=WAIT_MS)
    assert float(s.panels.motion.sl_t.value) > 0
    tab.seen.update(times=times, wall_s=time.perf_counter() - t0)


async def compute_slice(tab: Tab) -> None:
    """Page 4: a workspace slice of 7 cells per angle; the page reports its feasible count, the cloud is in
    page 4's scene with that many points."""
    page, s = tab.page, tab.session
    t0 = time.perf_counter()
    await open_tab(page, "Workspace")
    box = page.get_by_label("Grid per angle", exact=True)
    await box.fill("7")
    await box.press("Enter")
    await until(lambda: int(s.panels.workspace.num_ws_n.value) == 7, WAIT_S, "the grid size on the server")
    await page.get_by_role("button", name="Compute slice").click(timeout=WAIT_MS)
    loc = page.get_by_text(re.compile(r"\d+ feasible of \d+ grid poses")).first
    await loc.wait_for(timeout=WAIT_MS)
    n = int(re.search(r"(\d+) feasible of \d+ grid poses", await loc.inner_text()).group(1))
    assert n > 0
    cloud = await until(lambda: s.cloud.cloud, WAIT_S, "the cloud in page 4's scene")
    assert len(cloud.points) == n
    tab.seen.update(n_feasible=n, wall_s=time.perf_counter() - t0)


# ---- what each page and session must hold afterwards ------------------------------------------------------
def platform_at(tab: Tab) -> np.ndarray:
    return np.asarray(tab.session.view.platform.position, float)


def assert_at_own_pose(tab: Tab) -> None:
    """The page's manipulator (its scene's platform) is at its own session's pose."""
    st = tab.state
    want = frames(st.model, np.asarray(st.pose, float))[0].C
    np.testing.assert_allclose(platform_at(tab), want, atol=1e-6, err_msg=f"page {tab.role}'s platform moved")


async def slider_value(page) -> float:
    return float(await page.get_by_role("slider").first.get_attribute("aria-valuenow"))


async def check(tabs: dict[str, Tab], explorer) -> None:
    t1, t2, t3, t4 = (tabs[r] for r in ROLES)
    job_id = t2.seen["job_id"]
    a1 = t1.seen["a"]
    # four sessions, each its own state, executor, scene drawing
    sessions = [t.session for t in tabs.values()]
    assert len({t.sid for t in tabs.values()}) == 4 and all(explorer.sessions.get(t.sid) is t.session
                                                             for t in tabs.values())
    for attr in ("state", "view", "cloud", "front3d", "panels"):
        assert len({id(getattr(s, attr)) for s in sessions}) == 4, attr
    assert len({id(s.state.executor) for s in sessions}) == 4
    # the dragged a: page 1 only (session, its slider on the page, its numbers)
    assert t1.state.a == pytest.approx(a1) and a1 != 0.83
    for t in (t2, t3, t4):
        assert (t.state.a, t.state.alpha) == (0.83, 0.46), (t.role, t.state.a, t.state.alpha)
        assert float(t.session.panels.design.sl_a.value) == pytest.approx(0.83)
    await asyncio.gather(*(open_tab(t.page, "Design") for t in (t2, t3, t4)))
    assert await slider_value(t1.page) == pytest.approx(a1)
    for t in (t2, t3, t4):
        assert await slider_value(t.page) == pytest.approx(0.83), t.role
        text = await body(t.page)
        assert "Selected design a = 0.8300" in text and f"Selected design a = {a1:.4f}" not in text, t.role
    # the job: its front is page 2's; the others show what they showed before (not that job)
    for t in (t1, t3, t4):
        assert job_id[:8] not in t.state.front_title, (t.role, t.state.front_title)
        assert f"[{job_id[:8]}]" not in await t.page.get_by_role("combobox", name="Front of job").input_value()
        assert f"job {job_id}" not in await body(t.page)  # its progress lines are page 2's
        assert t.session.panels.jobs.job_id is None and "No job started" in t.session.panels.jobs.md_job.content
    assert explorer.shared.jobs[job_id]["owner"] == t2.state.name
    # the motion: page 3 only; page 3's machine at the paused frame, everyone else's at their own pose
    m = t3.state.motion
    assert m is not None and float(t3.session.panels.motion.sl_t.value) > 0
    i = t3.session.panels.motion._frame_index(float(t3.session.panels.motion.sl_t.value))
    np.testing.assert_allclose(platform_at(t3), m["frames"][i].C, atol=1e-6)
    assert np.linalg.norm(platform_at(t3) - frames(t3.state.model, np.asarray(t3.state.pose))[0].C) > 1e-4
    for t in (t1, t2, t4):
        assert t.state.motion is None and float(t.session.panels.motion.sl_t.value) == 0.0, t.role
        assert t.session.panels.motion.btn_play.disabled and not t.session.panels.motion.playing
        assert_at_own_pose(t)
    # the slice: page 4's scene only
    assert t4.session.cloud.cloud is not None
    for t in (t1, t2, t3):
        assert t.session.cloud.cloud is None, t.role
        assert "Slice at h" not in t.session.panels.workspace.md_ws.content, t.role
    # four distinct states
    states = {(round(t.state.a, 4), job_id[:8] in t.state.front_title, t.state.motion is not None,
               t.session.cloud.cloud is not None) for t in tabs.values()}
    assert len(states) == 4, states
    # by design, the job list is shared: page 3 lists page 2's job after "Refresh jobs", and then shows its
    # own default front (its own newest non-empty job's, else anyone's newest non-empty one)
    label = explorer.shared.jobs[job_id]["label"]
    await t3.page.get_by_role("button", name="Refresh jobs").click(timeout=WAIT_MS)
    await until(lambda: label in t3.session.panels.front.dd_job.options, WAIT_S, "page 3 listing page 2's job")
    best = await asyncio.to_thread(explorer.shared.default_front_job, t3.state.name)
    await until(lambda: t3.session.panels.front.dd_job.value == best["label"], WAIT_S, "page 3's default front")
    await t3.page.get_by_role("combobox", name="Front of job").click(timeout=WAIT_MS)
    await t3.page.get_by_role("option", name=label, exact=True).wait_for(timeout=WAIT_MS)
    await t3.page.keyboard.press("Escape")
    assert job_id[:8] not in t1.state.front_title and job_id[:8] not in t4.state.front_title


async def four_browsers(explorer, shots_dir) -> dict:
    from playwright.async_api import async_playwright

    out: dict = {}
    async with async_playwright() as p:
        browser = await p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        tabs: dict[str, Tab] = {}
        try:
            t0 = time.perf_counter()
            taken: set = set()
            for role in ROLES:
                tabs[role] = await open_page(browser, explorer, role, taken)
            await asyncio.gather(*(wait_loaded(t, t0) for t in tabs.values()))
            out["load_s"] = time.perf_counter() - t0
            t1 = time.perf_counter()
            others = [tabs[r] for r in ("drag", "job", "slice")]
            await asyncio.gather(drag_a(tabs["drag"], explorer), run_job(tabs["job"], explorer),
                                 play_motion(tabs["motion"], others), compute_slice(tabs["slice"]))
            out["scenarios_s"] = time.perf_counter() - t1
            t2 = time.perf_counter()
            await check(tabs, explorer)
            out["check_s"] = time.perf_counter() - t2
            out["errors"] = {r: list(t.errors) for r, t in tabs.items()}
            out["seen"] = {r: t.seen for r, t in tabs.items()}
            out["sids"] = [t.sid for t in tabs.values()]
            for t in tabs.values():
                await t.ctx.close()
        except Exception:
            for t in tabs.values():  # what each page showed when it failed (best effort: the failure is the one)
                with contextlib.suppress(Exception):
                    await t.page.screenshot(path=str(shots_dir / f"four_browsers_{t.role}.png"), timeout=30_000)
            raise
        finally:
            await browser.close()
    return out


def run_in_thread(coro_fn, *args):
    """``asyncio.run(coro_fn(*args))`` in a thread of its own (this thread may hold the sync Playwright of the
    other browser tests, whose event loop must not see another one); its exception is raised here."""
    box: dict = {}

    def main():
        try:
            box["value"] = asyncio.run(coro_fn(*args))
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test's thread
            box["error"] = exc
    th = threading.Thread(target=main, name="four-browsers")
    th.start()
    th.join()
    if "error" in box:
        raise box["error"]
    return box["value"]


def test_four_browsers_at_once_each_see_their_own_state(explorer, shots_dir):
    import os

    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is not installed (apt-get install chromium)")
    t0 = time.perf_counter()
    out = run_in_thread(four_browsers, explorer, shots_dir)
    seen = out["seen"]
    print(f"\n[measure] four pages loaded in {out['load_s']:.1f} s (each: "
          f"{', '.join(str(round(seen[r]['loaded_s'])) for r in ROLES)} s); the four scenarios together "
          f"{out['scenarios_s']:.1f} s (drag {seen['drag']['wall_s']:.1f} s, job {seen['job']['wall_s']:.1f} s, "
          f"motion {seen['motion']['wall_s']:.1f} s, slice {seen['slice']['wall_s']:.1f} s); the checks "
          f"{out['check_s']:.1f} s; the whole test {time.perf_counter() - t0:.1f} s")
    print(f"[note] page 1: a → {seen['drag']['a']} (V_T {seen['drag']['v0']} → {seen['drag']['v']}); page 2: "
          f"job {seen['job']['job_id'][:8]} progress {[ln[2] for ln in seen['job']['progress']]}, "
          f"{seen['job']['n_front']} front designs; page 3: t = {seen['motion']['times']} s; page 4: "
          f"{seen['slice']['n_feasible']} feasible orientations")
    assert out["errors"] == {r: [] for r in ROLES}, out["errors"]
    # the closed contexts' sessions are gone with them
    deadline = time.time() + 30
    while time.time() < deadline and any(sid in explorer.sessions for sid in out["sids"]):
        time.sleep(0.2)
    assert not [sid for sid in out["sids"] if sid in explorer.sessions]
