"""``rpsp check``: one design against a spec from the shell, the numbers of POST /api/v1/designs/check (the
core's check_design), its table, and bad input as exit code 2 with one line naming the option and field."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rpsp.model import make_model
from rpsp.spec import Spec, check_design

RPSP = shutil.which("rpsp") or str(Path(sys.executable).parent / "rpsp")
SPEC = {"envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.1, 0.05, 0.05, 0.1], "n": 4},
        "duty_cycles": [{"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.05,
                                                         "frequency": 0.5, "centre": [1.95, 0, 0, 0.7854],
                                                         "duration": 4.0}, "n_samples": 201}],
        "limits": {"force_max": 60.0, "speed_max": 0.5}}


def run(*args, timeout=120):
    return subprocess.run([RPSP, *args], capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def _write(tmp_path, obj, name="spec.json"):
    p = tmp_path / name
    p.write_text(obj if isinstance(obj, str) else json.dumps(obj))
    return str(p)


def test_help():
    r = run("check", "--help")
    assert r.returncode == 0 and "usage: rpsp check" in r.stdout and "--spec" in r.stdout


def test_json_is_the_cores_check(tmp_path):
    r = run("check", "--a", "0.83", "--alpha", "0.46", "--params", '{"m_sc": 20.0}', "--spec",
            _write(tmp_path, SPEC), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    ref = check_design(make_model(0.83, 0.46, params={"m_sc": 20.0}), Spec.from_dict(SPEC)).to_dict()
    assert out == ref
    assert out["meets_spec"] is False and out["duty_cycles"][0]["exceeded"] == ["force_max"]  # ~80 N > 60 N


def test_table(tmp_path):
    r = run("check", "--a", "0.83", "--alpha", "0.46", "--spec", _write(tmp_path, SPEC))
    assert r.returncode == 0, r.stderr
    ref = check_design(make_model(0.83, 0.46), Spec.from_dict(SPEC))
    lines = r.stdout.splitlines()
    assert lines[0] == "design a = 0.83 m, alpha = 0.46 rad (preset default)"
    assert lines[1] == f"meets spec: {'yes' if ref.meets_spec else 'no'}"
    assert any(line.startswith("envelope: contained (256 points, 0 infeasible)") for line in lines)
    row = next(line for line in lines if line.strip().startswith("force peak (N)"))
    assert [float(x) for x in row.split()[3:]] == pytest.approx(list(ref.duty_cycles[0].force_peak), rel=1e-5)
    assert any("energy per cycle: net" in line and "positive part" in line for line in lines)


@pytest.mark.parametrize("spec, reason", [
    ({"envelope": {"centre": [1.95, 0, 0, 0.7854], "half_widths": [0.1, 0.05, -0.05, 0.1]}},
     "--spec: envelope.half_widths.2: Input should be greater than or equal to 0"),
    ({"envelope": {"centre": [1.95, 0, 0, 0.7854], "half_widths": [2.0, 0.05, 0.05, 0.1]}},
     "--spec: spec.envelope.half_widths[0]: the lowest heave"),
    ({"limits": {"force": 1}}, "--spec: limits.force: Extra inputs are not permitted"),
    ({"duty_cycles": [{"name": "p", "trajectory": {"kind": "paper"}, "n_samples": 30000}]},
     "--spec: duty_cycles.0.n_samples: n_samples: 30000 exceeds the server limit max_trajectory_samples"),
    ([1], "--spec: "),
    ("{", "is not valid JSON"),
])
def test_bad_spec_exit_2_one_line(tmp_path, spec, reason):
    r = run("check", "--a", "0.83", "--alpha", "0.46", "--spec", _write(tmp_path, spec))
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("rpsp check: ") and reason in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_bad_design_and_missing_file_exit_2(tmp_path):
    r = run("check", "--a", "0.1", "--alpha", "0.46", "--spec", _write(tmp_path, {}))
    assert r.returncode == 2 and r.stderr.startswith("rpsp check: --a: ")
    r = run("check", "--a", "0.83", "--alpha", "0.46", "--params", '{"s_min": 3}', "--spec", _write(tmp_path, {}))
    assert r.returncode == 2 and r.stderr.startswith("rpsp check: --params: s_min: must be < s_max")
    r = run("check", "--a", "0.83", "--alpha", "0.46", "--spec", str(tmp_path / "none.json"))
    assert r.returncode == 2 and "rpsp check: --spec: cannot read" in r.stderr
