"""The soak test's short form: faults under load with real processes (benchmarks/soak.py --short).

Two Celery workers, uvicorn with two worker processes and a private Redis with AOF; 32 clients; a worker
SIGKILLed, Redis restarted and a uvicorn process SIGKILLed while a sweep, a batch and an optimize job run.
The script itself checks the jobs' numbers against the core and the status codes; here its exit code and
its printed figures are checked.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.redis, pytest.mark.slow, pytest.mark.timeout(600)]

SOAK = Path(__file__).resolve().parents[2] / "benchmarks" / "soak.py"


def test_soak_short(tmp_path):
    out = tmp_path / "soak.json"
    p = subprocess.run([sys.executable, str(SOAK), "--short", "--json", str(out)], capture_output=True, text=True,
                       timeout=570, stdin=subprocess.DEVNULL)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-4000:]
    assert "SOAK OK" in p.stdout
    fig = json.loads(out.read_text())
    assert fig["failures"] == []
    codes = fig["by_code"]
    assert int(codes.get("503", 0)) > 0, "no client saw the Redis outage: the fault did not land under load"
    assert fig["503_with_retry_after"] == int(codes.get("503", 0))
    assert not [c for c in codes if c not in ("200", "503", "-1")], codes
    # requests on the killed uvicorn process at most: one per client
    assert fig["connection_errors"] <= fig["clients"]
    assert fig["by_route"]["kinematics"].get("503", 0) == 0  # needs no Redis: served through the outage
    assert fig["uvicorn_replacement_s"] < 30
