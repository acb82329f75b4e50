"""The ``rpsp`` entry point on bad input: exit code 2, one stderr line naming the option and the reason, no
traceback; the limits are the API's (``rpsp_services.Settings``, from the environment). Also the progress
bars (whole units) and ``rpsp evaluate``'s units.

Every case runs the installed console script in a subprocess; each fails before any design is evaluated.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXE = Path(sys.executable).with_name("rpsp")
RPSP = [str(EXE)] if EXE.exists() else [sys.executable, "-m", "rpsp_cli"]


def run(*args, env=None, timeout=120):
    e = {k: v for k, v in os.environ.items() if not k.startswith("RPSP_") and k != "REDIS_URL"}
    e.update(env or {})
    return subprocess.run(RPSP + [str(a) for a in args], capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL, env=e)


def assert_one_line_error(r, command: str, option: str, reason: "str | re.Pattern") -> str:
    err = r.stderr.strip()
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr, r.stderr
    assert len(err.splitlines()) == 1, f"expected one stderr line, got:\n{r.stderr}"
    assert err.startswith(f"rpsp {command}: ") or (command == "" and err.startswith("rpsp: ")), err
    assert option in err, (option, err)
    if isinstance(reason, re.Pattern):  # where the API's wording may move between schema and core
        assert reason.search(err), (reason.pattern, err)
    else:
        assert reason.lower() in err.lower(), (reason, err)
    assert "it/s" not in err and "%|" not in err, f"a progress bar leaked into the error: {err}"
    return err


DESIGN = ["--a", "0.83", "--alpha", "0.46"]

#: (command args, option named, reason named); one bad value for every option of every subcommand
CASES = [
    # sweep: the two named in the issue, then every other option
    (["sweep", "--n-a", "-3", "--n-alpha", "3"], "--n-a", "greater than or equal to 1"),
    (["sweep", "--n-a", "0", "--n-alpha", "3"], "--n-a", "greater than or equal to 1"),
    (["sweep", "--n-a", "3", "--n-alpha", "0"], "--n-alpha", "greater than or equal to 1"),
    (["sweep", "--n-a", "x", "--n-alpha", "3"], "--n-a", "invalid int value"),
    (["sweep", "--n-a", "300", "--n-alpha", "300"], "--n-a x --n-alpha", "max_sweep_designs = 40000"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--resolution", "foo"], "--resolution",
     "'coarse', 'standard' or 'fine'"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--resolution", "1x4"], "--resolution", "n_h"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--resolution", "100x4"], "--resolution", "max_n_h = 64"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--resolution", "12x"], "--resolution", "N_HxN_PHI"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--processes", "0"], "--processes", "greater than or equal to 1"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--preset", "nope"], "--preset", "'default' or 'paper'"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--params", '{"kci_min": 2}'], "--params",
     re.compile(r"kci_min: (must be < 1|Input should be less than 1)")),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--params", '{"nope": 1}'], "--params", "nope"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--params", "{"], "--params", "not valid JSON"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--params", "[1]"], "--params", "JSON object"),
    (["sweep", "--n-a", "2", "--n-alpha", "2", "--out", "/nonexistent-dir/x.json"], "--out", "does not exist"),
    # optimize
    (["optimize", "--population", "0"], "--population", "greater than or equal to 4"),
    (["optimize", "--population", "501"], "--population", "max_population = 500"),
    (["optimize", "--iterations", "0"], "--iterations", "greater than or equal to 1"),
    (["optimize", "--iterations", "1001"], "--iterations", "max_iterations = 1000"),
    (["optimize", "--population", "100", "--iterations", "1000"], "--population x (--iterations + 1)",
     "max_evaluations = 50000"),
    (["optimize", "--seed", "-1"], "--seed", "greater than or equal to 0"),
    (["optimize", "--algorithm", "nope"], "--algorithm", "'mogeo', 'mopso', 'nsga2' or 'nsga3'"),
    (["optimize", "--resolution", "0x4"], "--resolution", "n_h"),
    (["optimize", "--a-bounds", "1.0", "0.5"], "--a-bounds", "lo < hi"),
    (["optimize", "--a-bounds", "0.1", "0.5"], "--a-bounds", "[0.45, 1.5]"),
    (["optimize", "--alpha-bounds", "0", "nan"], "--alpha-bounds", "finite number"),
    (["optimize", "--alpha-bounds", "0", "3"], "--alpha-bounds", "[0, pi/2]"),
    (["optimize", "--processes", "0"], "--processes", "greater than or equal to 1"),
    (["optimize", "--preset", "nope"], "--preset", "'default' or 'paper'"),
    (["optimize", "--params", '{"a_min": 2}'], "--params", "a_min"),
    (["optimize", "--out", "/nonexistent-dir/x.json"], "--out", "does not exist"),
    # evaluate
    (["evaluate", "--a", "0.1", "--alpha", "0.46"], "--a", "greater than or equal to 0.45"),
    (["evaluate", "--a", "nan", "--alpha", "0.46"], "--a", "finite number"),
    (["evaluate", "--a", "0.83", "--alpha", "3"], "--alpha", "less than or equal to 1.57"),
    (["evaluate", "--a", "0.83"], "--alpha", "required"),
    (["evaluate", *DESIGN, "--resolution", "standardx"], "--resolution", "N_HxN_PHI"),
    (["evaluate", *DESIGN, "--resolution", "8x200"], "--resolution", "max_n_phi = 64"),
    (["evaluate", *DESIGN, "--preset", "nope"], "--preset", "'default' or 'paper'"),
    (["evaluate", *DESIGN, "--params", '{"m_sc": -1}'], "--params",
     re.compile(r"m_sc: (must be >= 0|Input should be greater than or equal to 0)")),
    (["evaluate", *DESIGN, "--params", '{"I_mp": [1, 2]}'], "--params", "I_mp"),
    # serve, worker, explorer, reproduce, and the command itself
    (["serve", "--port", "70000"], "--port", "[1, 65535]"),
    (["serve", "--port", "x"], "--port", "invalid port"),
    (["serve", "--explorer-port", "0"], "--explorer-port", "[1, 65535]"),
    (["serve", "--explorer-port", "8000"], "--explorer-port", "must differ from --port"),
    (["serve", "--workers", "0"], "--workers", "must be >= 1"),
    (["serve", "--log-level", "loud"], "--log-level", "must be one of"),
    (["serve", "--host", "no-such-host.invalid"], "--host", "cannot resolve"),
    (["serve", "--explorer-host", "no-such-host.invalid"], "--explorer-host", "cannot resolve"),
    (["worker", "--concurrency", "0"], "--concurrency", "must be >= 1"),
    (["worker", "--loglevel", "loud"], "--loglevel", "must be one of"),
    (["worker", "--pool", "nope"], "--pool", "invalid choice"),
    (["worker"], "REDIS_URL", "is not set"),
    (["explorer", "--port", "0"], "--port", "[1, 65535]"),
    (["explorer", "--api-url", "ftp://x"], "--api-url", "http://HOST:PORT"),
    (["explorer", "--host", "no-such-host.invalid"], "--host", "cannot resolve"),
    (["reproduce"], "--out", "required"),
    (["nope"], "COMMAND", "invalid choice"),
]


@pytest.fixture(scope="module")
def case_results(request):
    """The selected cases' subprocesses, four at a time (each spends its ~1-2 s importing, not computing)."""
    from concurrent.futures import ThreadPoolExecutor

    keys = [tuple(item.callspec.params["args"]) for item in request.session.items
            if getattr(item, "originalname", "") == "test_bad_value_exit_2_one_line"] or [tuple(c[0]) for c in CASES]
    with ThreadPoolExecutor(4) as pool:
        return dict(zip(keys, pool.map(lambda k: run(*k), keys)))


@pytest.mark.parametrize("args, option, reason", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_bad_value_exit_2_one_line(case_results, args, option, reason):
    command = args[0] if args[0] in ("serve", "worker", "explorer", "evaluate", "optimize", "sweep",
                                     "reproduce") else ""
    assert_one_line_error(case_results[tuple(args)], command, option, reason)


def test_limits_come_from_the_environment():
    """The CLI applies the service's Settings, read from RPSP_* like the API's."""
    r = run("optimize", "--population", "6", env={"RPSP_MAX_POPULATION": "5"})
    assert_one_line_error(r, "optimize", "--population", "max_population = 5")
    r = run("sweep", "--n-a", "3", "--n-alpha", "3", env={"RPSP_MAX_SWEEP_DESIGNS": "8"})
    assert_one_line_error(r, "sweep", "--n-a x --n-alpha", "9 exceeds the server limit max_sweep_designs = 8")
    r = run("optimize", env={"RPSP_MAX_POPULATION": "1"})  # a bad deployment setting, named
    assert_one_line_error(r, "optimize", "RPSP_MAX_POPULATION", "greater than or equal to 2")


def test_messages_are_the_apis(tmp_path):
    """Same validation, same message: the CLI's reason is the msg of the API's 422 for the same request."""
    from fastapi.testclient import TestClient
    from rpsp_api.main import create_app
    from rpsp_services import Settings

    app = create_app(Settings(redis_url=None, api_token=None, cors_origins="", processes=1))
    try:
        with TestClient(app) as c:
            pairs = [
                ({"kind": "sweep", "n_a": -3, "n_alpha": 3}, ["sweep", "--n-a", "-3", "--n-alpha", "3"]),
                ({"kind": "optimize", "population": 501}, ["optimize", "--population", "501"]),
                ({"kind": "optimize", "bounds": {"a": [1.0, 0.5]}}, ["optimize", "--a-bounds", "1.0", "0.5"]),
                ({"kind": "optimize", "params": {"kci_min": 2}}, ["optimize", "--params", '{"kci_min": 2}']),
            ]
            for body, args in pairs:
                detail = c.post("/api/v1/jobs", json=body).json()["detail"][0]["msg"]
                msg = detail.removeprefix("Value error, ")
                core = msg.split(": ", 1)[1] if re.match(r"^[a-z_]+: ", msg) else msg
                err = run(*args).stderr.strip()
                assert core in err, (core, err)
    finally:
        app.state.services.close()


def test_optimize_progress_counts_iterations(tmp_path):
    out = tmp_path / "front.json"
    r = run("optimize", "--algorithm", "nsga2", "--population", "4", "--iterations", "3", "--resolution", "4x4",
            "--out", out)
    assert r.returncode == 0, r.stderr[-2000:]
    bar = r.stderr.replace("\r", "\n")
    assert re.search(r"nsga2: 100%.*\b3/3 \[", bar), bar
    assert not re.search(r"\d\.\d+/1\.0\b", bar), bar  # no fractional counts such as 0.83/1.0
    assert re.search(r"it/s|s/it", bar) and "evals=16" in bar, bar
    assert out.is_file()


def test_sweep_progress_counts_designs(tmp_path):
    r = run("sweep", "--n-a", "2", "--n-alpha", "2", "--resolution", "4x4", "--processes", "1",
            "--out", tmp_path / "s.json")
    assert r.returncode == 0, r.stderr[-2000:]
    bar = r.stderr.replace("\r", "\n")
    assert re.search(r"sweep: 100%.*\b4/4 \[.*design", bar), bar


def test_evaluate_prints_units():
    r = run("evaluate", *DESIGN, "--resolution", "6x6")
    assert r.returncode == 0, r.stderr[-2000:]
    rows = {line.split(":", 1)[0].strip(): line.split(":", 1)[1].strip() for line in r.stdout.splitlines()}
    assert rows["a"] == "0.83 m" and rows["alpha"] == "0.46 rad"
    assert rows["volume"].endswith("m·rad³ (V_T)") and rows["inv_volume"].endswith("1/(m·rad³)")
    assert rows["gamma_pt"].split()[1] == "W" and rows["h_range"].endswith("] m")
    assert rows["wall_s"].endswith(" s") and rows["resolution"] == "6x6 (n_h x n_phi)"
    assert rows["lambda_max"].split()[1] == "W" and rows["n_feasible"].endswith("cells")


def test_reproduce_out_must_be_a_directory(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("x")
    assert_one_line_error(run("reproduce", "--out", f, "--quick"), "reproduce", "--out", "is a file")
    assert_one_line_error(run("reproduce", "--out", f / "sub", "--quick"), "reproduce", "--out", "cannot create")


def test_python_m_rpsp_cli():
    r = subprocess.run([sys.executable, "-m", "rpsp_cli", "sweep", "--n-a", "0", "--n-alpha", "1"],
                       capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert_one_line_error(r, "sweep", "--n-a", "greater than or equal to 1")
