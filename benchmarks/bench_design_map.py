"""How long the explorer's design map takes to appear and to refine, in headless Chromium.

    python benchmarks/bench_design_map.py --api-url http://127.0.0.1:8000 [--levels 5,9,17,33]

Against a running API (start a fresh one for an empty evaluation cache: ``rpsp serve`` or uvicorn in embedded
mode), starts the explorer (``rpsp_explorer.app.build_server``) in this process, opens one page in Debian's
``/usr/bin/chromium`` through Playwright and waits until the map's last level is drawn. Prints, with
``os.getloadavg()`` before and after: each level's job (submit → rows read) and the time from ``page.goto``
to that level's grid drawn in the page's session.
"""

from __future__ import annotations

import argparse
import os
import time

from rpsp_explorer.testing import CHROMIUM, CHROMIUM_ARGS, free_port


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--api-url", required=True)
    ap.add_argument("--levels", default="", help="n of the n x n sweeps, e.g. 5,9 (default: the explorer's)")
    ap.add_argument("--timeout", type=float, default=900.0)
    args = ap.parse_args()
    if args.levels:
        os.environ["RPSP_EXPLORER_MAP_LEVELS"] = args.levels
    from playwright.sync_api import sync_playwright
    from rpsp_explorer.app import build_server

    _, handle = build_server(args.api_url, "127.0.0.1", free_port())
    print(f"levels {handle.shared.map_levels}; load before {tuple(round(x, 1) for x in os.getloadavg())}")
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            t0 = time.time()
            page.goto(handle.url)
            deadline = t0 + args.timeout
            s = comp = None
            while time.time() < deadline:
                if handle.sessions:
                    s = list(handle.sessions.values())[-1]
                    comp = s.panels.map.computation
                    if comp is not None and (comp.done or comp.failed) and s.panels.map.drawn_grid is comp.grid:
                        break
                time.sleep(0.5)
            if comp is None or not comp.done:
                raise SystemExit(f"the map did not finish in {args.timeout:.0f} s: {comp and comp.describe()}")
            built = s.panels.map._t0 - t0
            print(f"session built {built:.1f} s after page.goto")
            for t in comp.timings:
                print(f"  job {t['n']}x{t['n']}: {t['job_s']:.1f} s")
            for m in s.state.timings.get("map_shown", []):
                print(f"  {m['n']}x{m['n']} drawn {m['since_page_s'] + built:.1f} s after page.goto")
            browser.close()
    finally:
        handle.stop()
    print(f"load after {tuple(round(x, 1) for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
