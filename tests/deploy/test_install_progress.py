"""The set-up step of scripts/serve.sh and scripts/test.sh shows progress while pip installs (the first run
used to be silent for ~100 s). The progress filter is fed pip's real output format here; the install
itself runs in every fresh-clone CI run."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

PIP_OUTPUT = "\n".join(
    ["Obtaining file:///x"]
    + [f"Collecting pkg{i}>=1.0 (from rpsp==0.1.0)" for i in range(23)]
    + ["  Downloading pkg0-1.0-py3-none-any.whl (10 kB)", "Installing collected packages: pkg0, pkg1",
       "Successfully installed pkg0-1.0 pkg1-1.0"]) + "\n"


def test_pip_output_becomes_progress_lines():
    env = {**os.environ, "RPSP_SKIP_INSTALL": "1", "VIRTUAL_ENV": os.environ.get("VIRTUAL_ENV", str(ROOT / ".venv"))}
    r = subprocess.run(["bash", "-c", "source scripts/_env.sh && rpsp_pip_progress"], cwd=ROOT, env=env,
                       input=PIP_OUTPUT, capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stderr.splitlines() if "  " in x and x.startswith("[rpsp]")]
    assert [x.split(":")[0] for x in lines[:3]] == ["[rpsp]   collecting packages"] * 3  # packages 1, 11, 21
    assert "23 so far" not in r.stderr and "21 so far (pkg20>=1.0" in r.stderr
    assert "installing 23 packages" in r.stderr and "installed (" in r.stderr
