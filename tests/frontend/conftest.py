"""Fixtures of the explorer's browser tests: the real API (uvicorn in a subprocess), the explorer (in this
process, via ``build_server``), and Debian's Chromium driven by Playwright (never a browser download)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from rpsp_explorer.testing import CHROMIUM, CHROMIUM_ARGS, free_port, start_api, stop_api

ROOT = Path(__file__).resolve().parents[2]
SHOTS = ROOT / "tests" / "_screenshots"


@pytest.fixture(scope="session")
def shots_dir() -> Path:
    SHOTS.mkdir(parents=True, exist_ok=True)
    return SHOTS


@pytest.fixture(scope="session")
def api_url(shots_dir):
    proc, url = start_api(shots_dir / "api.log", cwd=ROOT)
    yield url
    stop_api(proc)


@pytest.fixture(scope="session")
def explorer(api_url):
    from rpsp_explorer.app import build_server
    from rpsp_explorer.map_jobs import levels_from_env

    port = free_port()
    server, handle = build_server(api_url, "127.0.0.1", port)
    # the design map's sweeps: 5x5 then 9x9 (RPSP_EXPLORER_MAP_LEVELS overrides; the explorer's own 5, 9, 17,
    # 33 would keep both cores busy for minutes beside the other browser tests)
    handle.shared.map_levels = levels_from_env((5, 9))
    yield handle
    handle.stop()


@pytest.fixture(scope="session")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
