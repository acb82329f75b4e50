"""What the browser test modules share: a page that collects its console errors, the explorer session of a
new page, the console messages that are not the explorer's errors, the 3D canvas's box on the page, the
screen position of a world point for viser's camera, and a mouse click on a cell of the design map."""

from __future__ import annotations

import math
import time

import numpy as np

#: console errors of the software renderer, the favicon and a websocket torn down with its page, not ours
IGNORED_CONSOLE = ("software webgl", "swiftshader", "gpu stall", "favicon", "websocket connection")


def new_page(browser, viewport=None, **context_args):
    """A page in a fresh browser context (1400×900 unless ``viewport``) whose console errors (those not in
    ``IGNORED_CONSOLE``) and uncaught page errors are collected in ``page.console_errors``."""
    ctx = browser.new_context(viewport=viewport or {"width": 1400, "height": 900}, **context_args)
    pg = ctx.new_page()
    pg.console_errors = []

    def on_console(msg):
        if msg.type == "error" and not any(s in msg.text.lower() for s in IGNORED_CONSOLE):
            pg.console_errors.append(msg.text)
    pg.on("console", on_console)
    pg.on("pageerror", lambda exc: pg.console_errors.append(f"pageerror: {exc}"))
    return pg


def new_session(explorer, before: set, timeout_s: float = 120.0):
    """The explorer session of a page opened after ``before = set(explorer.sessions)`` was taken (the newest
    one when several appeared); AssertionError when none appears within ``timeout_s``."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        new = [s for cid, s in list(explorer.sessions.items()) if cid not in before]
        if new:
            return new[-1]
        time.sleep(0.1)
    raise AssertionError("no explorer session for the new page")


def canvas_box(page):
    """The bounding box of the largest canvas (the 3D view)."""
    best, area = None, 0.0
    for c in page.locator("canvas").all():
        b = c.bounding_box(timeout=90_000)  # a starved renderer on a loaded 2-core machine answers late
        if b and b["width"] * b["height"] > area:
            best, area = b, b["width"] * b["height"]
    return best


def project(cam, p, w, h):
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


def click_cell(page, s, i: int, j: int) -> None:
    """Click cell (i, j)'s centre on session ``s``'s map plane with the mouse, the camera put back where it
    starts (the cell of the grid drawn on the plane)."""
    from rpsp_explorer.session import CAMERA, CAMERA_FOV

    cam = s.client.camera
    cam.position, cam.look_at, cam.up_direction = CAMERA
    cam.fov = CAMERA_FOV
    time.sleep(1.0)
    plane = s.panels.map.plane
    g = plane.grid
    p = plane.to_scene(np.array([g.xs[i]]), np.array([g.ys[j]]))[0]
    box = canvas_box(page)
    x, y = project(s.client.camera, p, box["width"], box["height"])
    assert 0 < x < box["width"] and 0 < y < box["height"], f"cell ({i}, {j}) is off the canvas at ({x:.0f}, {y:.0f})"
    page.mouse.click(box["x"] + x, box["y"] + y)
