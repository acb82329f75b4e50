"""The README's worked example, "Sizing a platform to a specification", kept honest: its shell block writes the
spec and builds the optimize job's body exactly as a shell would (bash runs it, curl replaced by printf), the
body is a valid OptimizeJob of the API and is the job whose front the README shows; the chosen design's
``rpsp check`` (the real console script, on the spec the block wrote) prints what the README says it prints
(numbers to 6 significant digits, the words exactly), and its bold row in the front table is that design."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RPSP = shutil.which("rpsp") or str(Path(sys.executable).parent / "rpsp")
NUMBER = re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$")


def _section() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"^## Sizing a platform to a specification\n(.*?)(?=^## )", text, re.S | re.M)
    assert m, "README has no section 'Sizing a platform to a specification'"
    return m.group(1)


def _blocks(section: str) -> list[tuple[str, str]]:
    return re.findall(r"^```(\w*)\n(.*?)^```", section, re.S | re.M)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Run the README's bash block in a scratch directory, each curl replaced by printf of its body."""
    tmp = tmp_path_factory.mktemp("readme_example")
    bash = next(body for lang, body in _blocks(_section()) if lang == "bash")
    script = bash.replace("curl -s -X POST $API/api/v1/jobs -H 'content-type: application/json' -d", "printf '%s\\n'")
    script = "\n".join(line for line in script.splitlines() if not line.startswith("curl "))
    r = subprocess.run(["bash", "-euc", script], cwd=tmp, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return tmp, json.loads(r.stdout)


def test_the_request_is_the_job_that_was_run(written):
    from rpsp_api.schemas import OptimizeJob

    tmp, body = written
    spec = json.loads((tmp / "spec.json").read_text())
    assert body["spec"] == spec
    job = OptimizeJob.model_validate(body)  # what POST /api/v1/jobs accepts
    assert (job.algorithm, job.population, job.iterations, job.seed) == ("nsga3", 28, 10, 0)
    assert body["variables"] == {"a": [0.45, 1.2], "alpha": [0.1, 1.5], "s_min": [1.5, 1.9], "s_max": [2.0, 2.6]}
    assert body["objectives"] == ["stroke_range", "force_peak", "margin"] and body["params"] == {"m_sc": 28.0}
    assert spec["envelope"] == {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.1, 0.08, 0.08, 0.15], "n": 5}
    assert [c["trajectory"]["axis"] for c in spec["duty_cycles"]] == ["h", "phi_x"]
    assert spec["limits"] == {"force_max": 250.0, "speed_max": 0.6, "power_max": 60.0}


def _tokens(text: str) -> list[str]:
    return re.findall(r"[^\s,;:()\[\]{}\"]+", text)


def test_the_chosen_designs_check_prints_what_the_readme_shows(written):
    tmp, _ = written
    out_block = next(body for lang, body in _blocks(_section()) if lang == "" and body.startswith("$ rpsp check"))
    command, *expected = out_block.rstrip("\n").splitlines()
    args = re.findall(r"'[^']*'|\S+", command[2:])[1:]  # after '$ rpsp'
    args = [a[1:-1] if a.startswith("'") else a for a in args]
    r = subprocess.run([RPSP, *args], cwd=tmp, capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stderr
    got = r.stdout.rstrip("\n").splitlines()
    assert len(got) == len(expected), r.stdout
    for g, e in zip(got, expected):
        tg, te = _tokens(g), _tokens(e)
        assert len(tg) == len(te), (g, e)
        for a, b in zip(tg, te):
            if NUMBER.match(b):
                assert float(a) == pytest.approx(float(b), rel=1e-5, abs=1e-9), (g, e)
            else:
                assert a == b, (g, e)
    assert got[1] == "meets spec: yes"

    # the bold row of the front table is this design, its margin the check's to the table's 3 digits
    row = next(line for line in _section().splitlines() if line.startswith("| **"))
    cells = [c.strip().strip("*") for c in row.strip("|").split("|")]
    a, alpha, s_min, s_max, stroke, force, margin = (float(c) for c in cells[:7])
    params = json.loads(args[args.index("--params") + 1])
    assert (a, alpha) == (float(args[args.index("--a") + 1]), float(args[args.index("--alpha") + 1]))
    assert (s_min, s_max, params["m_sc"]) == (params["s_min"], params["s_max"], 28.0)
    assert stroke == pytest.approx(s_max - s_min, abs=1e-4)
    env = next(line for line in got if line.startswith("envelope: contained"))
    assert float(re.search(r"margin ([-\d.e]+)", env).group(1)) == pytest.approx(margin, abs=5e-4)
    peaks = [float(x) for line in got if line.strip().startswith("force peak (N)") for x in line.split()[3:]]
    assert max(peaks) == pytest.approx(force, abs=0.05)
