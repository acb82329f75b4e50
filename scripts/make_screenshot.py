"""Regenerate docs/explorer.png: the explorer showing a sweep's front and a selected design.

Starts the real API (uvicorn, embedded mode) and the explorer on free loopback ports, runs a small sweep
through the API, opens Debian's Chromium headless via Playwright (no browser download), selects a front
design and saves the screenshot.

    .venv/bin/python scripts/make_screenshot.py [--out docs/explorer.png] [--n 5] [--resolution coarse]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "explorer.png"))
    ap.add_argument("--n", type=int, default=5, help="sweep grid n_a = n_alpha")
    ap.add_argument("--resolution", default="coarse")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    args = ap.parse_args()

    from playwright.sync_api import sync_playwright
    from rpsp_explorer.app import build_server
    from rpsp_explorer.testing import CHROMIUM_ARGS, free_port, start_api, stop_api

    api, api_url = start_api(Path(tempfile.mkdtemp(prefix="make_screenshot_")) / "api.log", cwd=ROOT)
    handle = None
    try:
        spec = {"kind": "sweep", "n_a": args.n, "n_alpha": args.n, "resolution": args.resolution}
        job = httpx.post(f"{api_url}/api/v1/jobs", json=spec, timeout=30).json()
        while True:
            st = httpx.get(f"{api_url}/api/v1/jobs/{job['id']}", timeout=10).json()
            print(f"sweep {st['status']} {100 * st['progress']:.0f} %", file=sys.stderr)
            if st["status"] in ("succeeded", "failed", "cancelled"):
                break
            time.sleep(1)
        if st["status"] != "succeeded":
            raise SystemExit(f"the sweep job ended {st['status']}: {st.get('message')}")

        _, handle = build_server(api_url, "127.0.0.1", free_port())
        handle.shared.register_job(job["id"], spec, status="succeeded")
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=args.chromium, headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(handle.url)
            page.get_by_text("API ").first.wait_for(timeout=60_000)
            deadline = time.time() + 60
            while time.time() < deadline and not (handle.sessions and list(handle.sessions.values())[0].state.front):
                time.sleep(0.3)
            s = list(handle.sessions.values())[0].state
            if s.front:  # select a mid-front design
                page.get_by_role("combobox", name="Front design").click()
                k = len(s.front) // 2 + 1
                page.get_by_role("option", name=f"#{k}:", exact=False).first.click()
            time.sleep(3)
            page.get_by_role("tab", name="Workspace").click()  # the feasible-orientation cloud at mid h
            page.get_by_role("button", name="Compute slice").click()
            page.get_by_text("feasible of").first.wait_for(timeout=60_000)
            page.get_by_role("tab", name="Design").click()
            time.sleep(2)
            for el in page.get_by_role("button", name="Close").all() + page.locator(
                    ".mantine-Notification-closeButton").all():
                try:
                    el.click(timeout=500)
                except Exception:  # noqa: BLE001 - cosmetic
                    pass
            time.sleep(1.5)
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=args.out)
            browser.close()
        print(f"wrote {args.out}", file=sys.stderr)
    finally:
        if handle is not None:
            handle.stop()
        stop_api(api)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
