"""docker-compose.yml and the Dockerfile, checked offline (no Docker engine needed).

The compose file is validated by Debian's docker-compose (v1) `config`, whose resolved output is also what the
structural checks read; without the binary they read the raw file with PyYAML (anchors and merge keys are
resolved by the YAML loader). Each Python service's `rpsp <subcommand>` must exist in the installed package
and accept every option the compose file passes to it.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "docker-compose.yml"
DOCKERFILE = ROOT / "Dockerfile"
PYTHON_SERVICES = {"api": "serve", "worker": "worker", "explorer": "explorer"}
REDIS_URL = "redis://redis:6379/0"


def _docker_compose() -> str | None:
    """The docker-compose binary; skips only when it is missing and we are not root (as root,
    scripts/test.sh installs it, so its absence is a failure)."""
    exe = shutil.which("docker-compose")
    if exe is None:
        if os.geteuid() == 0:
            pytest.fail("docker-compose is missing although running as root: scripts/test.sh installs it")
        return None
    return exe


def _compose_env() -> dict[str, str]:
    # Resolve the file as a user with no deployment settings would.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("RPSP_", "COMPOSE_", "DOCKER_"))}
    env.pop("REDIS_URL", None)
    return env


@pytest.fixture(scope="module")
def compose() -> dict:
    exe = shutil.which("docker-compose")
    if exe is not None:
        out = subprocess.run(
            [exe, "-f", str(COMPOSE), "config"],
            cwd=ROOT, env=_compose_env(), capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL,
        )
        assert out.returncode == 0, out.stderr
        return yaml.safe_load(out.stdout)
    return yaml.safe_load(COMPOSE.read_text())


def _command(service: dict) -> list[str]:
    cmd = service["command"]
    return cmd.split() if isinstance(cmd, str) else [str(c) for c in cmd]


def _env(service: dict) -> dict[str, str | None]:
    env = service.get("environment") or {}
    if isinstance(env, list):
        env = dict(item.split("=", 1) if "=" in item else (item, None) for item in env)
    return env


def _published_ports(service: dict) -> set[int]:
    ports = set()
    for p in service.get("ports") or []:
        if isinstance(p, dict):
            ports.add(int(p["published"]))
        else:
            parts = str(p).split("/")[0].split(":")
            ports.add(int(parts[-2] if len(parts) >= 2 else parts[-1]))
    return ports


def _volume_mounts(service: dict) -> list[tuple[str, str]]:
    mounts = []
    for v in service.get("volumes") or []:
        if isinstance(v, dict):
            mounts.append((v.get("source", ""), v["target"]))
        else:
            source, target = str(v).split(":")[:2]
            mounts.append((source, target))
    return mounts


def _rpsp() -> str:
    candidate = Path(sys.executable).with_name("rpsp")
    exe = str(candidate) if candidate.exists() else shutil.which("rpsp")
    assert exe, "the `rpsp` console script is not installed (pip install -e .)"
    return exe


def test_compose_file_is_valid():
    exe = _docker_compose()
    if exe is None:
        pytest.skip("docker-compose not installed (apt-get install docker-compose)")
    out = subprocess.run(
        [exe, "-f", str(COMPOSE), "config", "-q"],
        cwd=ROOT, env=_compose_env(), capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL,
    )
    assert out.returncode == 0, out.stderr


def test_services_are_declared(compose):
    assert set(compose["services"]) >= {"redis", *PYTHON_SERVICES}


@pytest.mark.parametrize("name", sorted(PYTHON_SERVICES))
def test_python_services_share_the_one_image(compose, name):
    service = compose["services"][name]
    build = service["build"]
    context = build if isinstance(build, str) else build.get("context", ".")
    assert (COMPOSE.parent / context).resolve() == ROOT
    dockerfile = "Dockerfile" if isinstance(build, str) else build.get("dockerfile", "Dockerfile")
    assert dockerfile == "Dockerfile"
    assert service.get("user", "rpsp") not in {"root", "0", "0:0"}


@pytest.mark.parametrize("name", sorted(PYTHON_SERVICES))
def test_service_command_exists_in_the_cli(compose, name):
    """`rpsp <subcommand> --help` exits 0 and lists every option the compose file passes."""
    cmd = _command(compose["services"][name])
    assert cmd[:2] == ["rpsp", PYTHON_SERVICES[name]], cmd
    out = subprocess.run(
        [_rpsp(), cmd[1], "--help"],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL, env=_compose_env(),
    )
    assert out.returncode == 0, f"`rpsp {cmd[1]} --help` exited {out.returncode}:\n{out.stdout}\n{out.stderr}"
    for option in (arg.split("=", 1)[0] for arg in cmd[2:] if arg.startswith("--")):
        assert re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", out.stdout), (
            f"`rpsp {cmd[1]} --help` does not list {option}:\n{out.stdout}"
        )


def test_api_and_worker_use_the_bundled_redis(compose):
    services = compose["services"]
    for name in ("api", "worker"):
        assert _env(services[name]).get("REDIS_URL") == REDIS_URL, name
        depends = services[name]["depends_on"]
        assert isinstance(depends, dict) and depends["redis"]["condition"] == "service_healthy", name


def test_api_serves_without_explorer_on_8000(compose):
    cmd = _command(compose["services"]["api"])
    assert "--no-explorer" in cmd
    assert cmd[cmd.index("--host") + 1] == "0.0.0.0"
    assert cmd[cmd.index("--port") + 1] == "8000"
    assert _published_ports(compose["services"]["api"]) == {8000}


def test_explorer_talks_to_the_api_over_http(compose):
    cmd = _command(compose["services"]["explorer"])
    assert cmd[cmd.index("--api-url") + 1] == "http://api:8000"
    assert cmd[cmd.index("--host") + 1] == "0.0.0.0"
    assert cmd[cmd.index("--port") + 1] == "8080"
    assert _published_ports(compose["services"]["explorer"]) == {8080}


def test_stop_grace_periods_cover_a_chunk_and_a_request(compose):
    def seconds(v) -> float:
        m = re.fullmatch(r"(\d+)(s|m)", str(v))
        assert m, v
        return float(m.group(1)) * (60 if m.group(2) == "m" else 1)

    from rpsp_services import Settings

    hard_limit = Settings().chunk_soft_time_limit_s + 10  # a chunk's hard time limit (celery_conf)
    assert seconds(compose["services"]["worker"]["stop_grace_period"]) >= hard_limit
    assert seconds(compose["services"]["api"]["stop_grace_period"]) >= 10


def test_worker_can_be_scaled(compose):
    worker = compose["services"]["worker"]
    assert "container_name" not in worker
    assert not worker.get("ports"), "published ports collide under --scale worker=N"
    cmd = _command(worker)
    assert cmd[cmd.index("--concurrency") + 1] == "2"


def test_redis_persists_on_a_named_volume_and_has_a_healthcheck(compose):
    redis = compose["services"]["redis"]
    assert str(redis["image"]).split(":")[0] == "redis" and str(redis["image"]).startswith("redis:7")
    cmd = _command(redis)
    assert cmd[cmd.index("--appendonly") + 1] == "yes"
    named = set(compose.get("volumes") or {})
    mounts = dict((target, source) for source, target in _volume_mounts(redis))
    assert mounts.get("/data") in named, f"/data must be a named volume, got {mounts}"
    test = redis["healthcheck"]["test"]
    test = " ".join(test) if isinstance(test, list) else test
    assert "redis-cli" in test and "ping" in test
    assert not redis.get("ports"), "Redis should not be published by default"


def _dockerfile_instructions() -> list[tuple[str, str]]:
    text = DOCKERFILE.read_text().replace("\\\n", " ")
    rows = []
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            keyword, _, rest = line.partition(" ")
            rows.append((keyword.upper(), rest.strip()))
    return rows


def test_dockerfile_runs_as_non_root_user():
    instructions = _dockerfile_instructions()
    users = [rest for keyword, rest in instructions if keyword == "USER"]
    assert users, "the Dockerfile never switches away from root"
    assert users[-1].split(":")[0] not in {"root", "0"}
    assert users[-1].split(":")[0] == "rpsp"
    runs = " ".join(rest for keyword, rest in instructions if keyword == "RUN")
    assert re.search(r"useradd\b.*\brpsp\b", runs)


def test_dockerfile_installs_runtime_dependencies_only():
    instructions = _dockerfile_instructions()
    assert ("FROM", "python:3.11-slim") in instructions
    runs = " ".join(rest for keyword, rest in instructions if keyword == "RUN")
    assert re.search(r"pip install (--\S+ )*\.(\s|$|&)", runs)
    assert "[dev]" not in runs


def test_redis_memory_is_bounded_and_only_the_cache_may_evict(compose, redis_factory):
    """The compose file's two Redis commands, run for real on private redis-servers: the job store is bounded
    with noeviction, the cache is bounded with allkeys-lru, and the service's start-up check finds nothing."""
    from rpsp_services.redis_policy import log_memory_warnings

    services = compose["services"]
    for name in ("api", "worker"):
        env = _env(services[name])
        assert env.get("RPSP_CACHE_REDIS_URL") == "redis://cache:6379/0", name
        assert services[name]["depends_on"]["cache"]["condition"] == "service_healthy", name
    assert not services["cache"].get("ports") and not services["cache"].get("volumes")
    started = {}
    for name, policy in (("redis", "noeviction"), ("cache", "allkeys-lru")):
        cmd = _command(services[name])
        assert cmd[0] == "redis-server"
        assert cmd[cmd.index("--maxmemory-policy") + 1] == policy, name
        srv = redis_factory(args=tuple(a for a in cmd[1:] if a != "/data"))
        got = srv.client().config_get("maxmemory*")
        assert int(got["maxmemory"]) > 0 and got["maxmemory-policy"] == policy, (name, got)
        started[name] = srv.client()
    assert log_memory_warnings(started["redis"], started["cache"]) == []
