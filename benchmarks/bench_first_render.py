"""First render of the explorer against a bare viser scene, in the same headless Chromium and the same run.

    python benchmarks/bench_first_render.py [--rounds 4] [--timeout 120] [--api-url URL]

Starts the real API (uvicorn in embedded mode, a subprocess; or uses ``--api-url``), the explorer
(``rpsp_explorer.app.build_server``) and two bare viser servers, all in this process on free loopback
ports. Each round opens one fresh browser context per server, one after the other (the order reverses
every round), in Debian's ``/usr/bin/chromium`` (SwiftShader WebGL) through Playwright.

**First render** = the time from ``page.goto`` to the first screenshot of the largest canvas that shows
at least ``MIN_BLUE`` pixels of the legs' blue (b > 150, r < 90: the explorer's leg cylinders, colour
(60, 110, 200)). The bare scene is four cylinders of that colour, as long and as thick as the explorer's
legs, where the legs stand, under the explorer's camera: both are "the manipulator is visible", measured
by the same screenshot loop (a screenshot every ``POLL_S`` s after the previous one returned). One bare
scene has viser's default material (what the target is set against), the other the explorer's
(``rpsp_explorer.drawing.SOLID``), so the gain of the material and the rest of the explorer show apart.
Also printed: the time to the ``<canvas>`` element. Prints each run, the medians, and explorer/bare for
both (median of the per-round ratios and ratio of the medians), with ``uptime``'s load.
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image
from playwright.sync_api import TimeoutError as PlaywrightTimeout
from rpsp_explorer.testing import CHROMIUM, CHROMIUM_ARGS, free_port, start_api, stop_api

ROOT = Path(__file__).resolve().parents[1]
VIEWPORT = {"width": 1400, "height": 900}
MIN_BLUE = 200
POLL_S = 0.1


def bare_server(port: int, material: dict | None = None):
    """A viser server whose scene is four blue cylinders where the explorer's legs stand, same camera;
    viser's default material, or ``material`` (e.g. the explorer's ``SOLID``)."""
    import viser

    from rpsp_explorer.drawing import CYLINDER, frames, model_for, segment
    from rpsp_explorer.session import CAMERA, CAMERA_FOV
    from rpsp_explorer.state import SessionState

    st = SessionState(lambda msg: None, name="bare")  # the explorer's initial design and pose
    fr = frames(model_for(st.a, st.alpha), np.asarray(st.pose))[0]
    st.close()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)

    @server.on_client_connect
    def _(client) -> None:
        cam = client.camera
        cam.position, cam.look_at, cam.up_direction = CAMERA
        cam.fov = CAMERA_FOV
        for i in range(4):
            mid, length, wxyz = segment(fr.A[i], fr.B[i])
            client.scene.add_cylinder(f"/leg_{i}", radius=0.055, height=length, color=CYLINDER,
                                      position=mid, wxyz=wxyz, **(material or {}))

    return server


def blue_pixels(page) -> int:
    """Leg-blue pixels in a screenshot of the largest canvas (0 while there is none)."""
    best, area = None, 0.0
    for c in page.locator("canvas").all():
        try:
            b = c.bounding_box(timeout=5_000)
        except PlaywrightTimeout:  # a canvas (re)mounting; the next poll sees it
            continue
        if b and b["width"] * b["height"] > area:
            best, area = b, b["width"] * b["height"]
    if best is None or area < 100:
        return 0
    png = page.screenshot(clip=best, timeout=60_000)
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)
    return int(((img[..., 2] > 150) & (img[..., 0] < 90)).sum())


def first_render(browser, url: str, timeout: float, seen=None) -> tuple[float | None, float | None]:
    """(goto → canvas element, goto → MIN_BLUE leg-blue pixels) in s, in a fresh context; None on timeout.
    ``seen()`` runs once the page rendered, before the context closes."""
    ctx = browser.new_context(viewport=VIEWPORT)
    page = ctx.new_page()
    try:
        t0 = time.perf_counter()
        page.goto(url)
        page.wait_for_selector("canvas", timeout=timeout * 1000)
        t_canvas = time.perf_counter() - t0
        while time.perf_counter() - t0 < timeout:
            if blue_pixels(page) >= MIN_BLUE:
                t = time.perf_counter() - t0
                if seen is not None:
                    seen()
                return t_canvas, t
            time.sleep(POLL_S)
        return t_canvas, None
    finally:
        ctx.close()


def load() -> str:
    return "%.2f %.2f %.2f" % os.getloadavg()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--timeout", type=float, default=120.0, help="s per page before a run counts as failed")
    ap.add_argument("--api-url", default=None, help="a running API (default: start one)")
    args = ap.parse_args()

    from playwright.sync_api import sync_playwright

    from rpsp_explorer.app import build_server

    api = None
    if args.api_url is None:
        api, api_url = start_api(Path(tempfile.mkdtemp(prefix="bench_first_render_")) / "api.log", cwd=ROOT)
    else:
        api_url = args.api_url
    from rpsp_explorer.drawing import SOLID

    _, handle = build_server(api_url, "127.0.0.1", free_port())
    bport, tport = free_port(), free_port()
    bare, bare_solid = bare_server(bport), bare_server(tport, SOLID)
    urls = {"bare": f"http://127.0.0.1:{bport}", "bare_solid": f"http://127.0.0.1:{tport}",
            "explorer": handle.url}
    times: dict[str, list[float]] = {k: [] for k in urls}
    ratios: dict[str, list[float]] = {"bare": [], "bare_solid": []}
    print(f"load at start (1, 5, 15 min): {load()}", flush=True)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
            first_render(browser, urls["bare"], args.timeout)  # warm-up: Chromium's first page, not counted
            for r in range(args.rounds):
                order = ("bare", "bare_solid", "explorer")
                order = order if r % 2 == 0 else order[::-1]
                got = {}
                for kind in order:
                    notes: list[str] = []

                    def seen() -> None:
                        for s in list(handle.sessions.values()):
                            notes.append(", ".join(f"{k} {v:.2f} s" for k, v in s.state.timings.items()
                                                   if isinstance(v, float)))
                    t_canvas, t = first_render(browser, urls[kind], args.timeout,
                                               seen if kind == "explorer" else None)
                    got[kind] = t
                    extra = f"  (session: {notes[0]})" if notes else ""
                    print(f"round {r + 1} {kind:10s}: canvas {t_canvas:6.2f} s, first render "
                          f"{'timeout' if t is None else f'{t:6.2f} s'}{extra}  load {load()}", flush=True)
                    if t is not None:
                        times[kind].append(t)
                for ref in ratios:
                    if got[ref] and got["explorer"]:
                        ratios[ref].append(got["explorer"] / got[ref])
            browser.close()
    finally:
        handle.stop()
        bare.stop()
        bare_solid.stop()
        if api is not None:
            stop_api(api)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"\nfirst render, median of {len(times['explorer'])} runs: bare (viser's default material) "
          f"{med['bare']:.2f} s, bare (the explorer's material {SOLID['material']}) {med['bare_solid']:.2f} s, "
          f"explorer {med['explorer']:.2f} s")
    for ref, what in (("bare", "bare"), ("bare_solid", "bare in the explorer's material")):
        print(f"explorer / {what}: ratio of medians {med['explorer'] / med[ref]:.3f}, median of per-round "
              f"ratios {statistics.median(ratios[ref]):.3f} ({', '.join(f'{x:.2f}' for x in ratios[ref])})")
    print(f"load at end (1, 5, 15 min): {load()}")


if __name__ == "__main__":
    main()
