#!/usr/bin/env bash
# The test command: `bash scripts/test.sh [pytest args...]`.
#
# 1. Python environment: ./.venv (unless a virtualenv is active) with `pip install -e ".[dev]"`.
# 2. System packages the tests need (redis-server, chromium, chromium-driver, docker-compose): installed with
#    apt-get when missing and running as root; otherwise a message says what to install.
# 3. Redis for the tests: RPSP_TEST_REDIS_URL points at 127.0.0.1:6379 when that answers, else at a private
#    redis-server on a free port, stopped on exit (RPSP_TEST_PRIVATE_REDIS=1 forces the private one).
# 4. Numba's on-disk cache filled once (rpsp._fast._warmup), so test processes load the kernels, not compile them.
# 5. `python -m pytest "$@"` runs every test. Exits non-zero on any failure, and when no test ran.
# Needs no stdin and no terminal (CI=true bash .ci/run </dev/null).
set -euo pipefail

# shellcheck source=scripts/_env.sh
source "$(dirname "${BASH_SOURCE[0]}")/_env.sh"
cd "$RPSP_ROOT"

# --- System packages ---------------------------------------------------------------------------------
# Debian package -> the command that shows it is installed.
declare -A RPSP_APT_COMMAND=(
    [redis-server]=redis-server
    [chromium]=chromium
    [chromium-driver]=chromedriver
    [docker-compose]=docker-compose
)
missing=()
for pkg in redis-server chromium chromium-driver docker-compose; do
    command -v "${RPSP_APT_COMMAND[$pkg]}" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ "${#missing[@]}" -gt 0 ]; then
    if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
        rpsp_log "installing system packages: ${missing[*]}"
        export DEBIAN_FRONTEND=noninteractive
        apt_log="$(mktemp "${TMPDIR:-/tmp}/rpsp-apt.XXXXXX")"
        if ! { apt-get update -q && apt-get install -y -q "${missing[@]}"; } </dev/null >"$apt_log" 2>&1; then
            cat "$apt_log" >&2
            rpsp_log "warning: apt-get could not install ${missing[*]} (output above); continuing"
        fi
        rm -f "$apt_log"
    else
        rpsp_log "warning: missing system packages: ${missing[*]}"
        rpsp_log "  install them with: sudo apt-get install -y ${missing[*]}"
        rpsp_log "  continuing; the tests that need them will be skipped or fail"
    fi
fi

# --- Hermetic settings -----------------------------------------------------------------------------------
# The same run locally and in CI: no deployment settings leak into the tests (each test sets what it needs).
unset REDIS_URL
while IFS= read -r name; do
    case "$name" in RPSP_TEST_*) ;; RPSP_*) unset "$name" ;; esac
done < <(compgen -e)
export PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1 MPLBACKEND=Agg
unset PYTHONPATH
export PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1
if [ -z "${RPSP_TEST_CHROMIUM:-}" ] && command -v chromium >/dev/null 2>&1; then
    RPSP_TEST_CHROMIUM="$(command -v chromium)"
    export RPSP_TEST_CHROMIUM
fi

# --- Redis -----------------------------------------------------------------------------------------------
redis_tmp=""
redis_pid=""
cleanup() {
    if [ -n "$redis_pid" ]; then
        kill "$redis_pid" 2>/dev/null || true
        for _ in $(seq 1 50); do # wait for it to go, so its port is free when we return
            kill -0 "$redis_pid" 2>/dev/null || break
            sleep 0.1
        done
    fi
    if [ -n "$redis_tmp" ]; then
        rm -rf "$redis_tmp"
    fi
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

redis_answers() { # host port
    [ "$(redis-cli -h "$1" -p "$2" ping 2>/dev/null </dev/null || true)" = "PONG" ]
}

if [ -n "${RPSP_TEST_REDIS_URL:-}" ]; then
    rpsp_log "using RPSP_TEST_REDIS_URL=$RPSP_TEST_REDIS_URL from the environment"
elif [ "${RPSP_TEST_PRIVATE_REDIS:-}" != 1 ] && command -v redis-cli >/dev/null 2>&1 &&
    redis_answers 127.0.0.1 6379; then
    export RPSP_TEST_REDIS_URL="redis://127.0.0.1:6379/0"
    rpsp_log "using the Redis answering on 127.0.0.1:6379"
elif command -v redis-server >/dev/null 2>&1 && command -v redis-cli >/dev/null 2>&1; then
    redis_tmp="$(mktemp -d "${TMPDIR:-/tmp}/rpsp-redis.XXXXXX")"
    port="$(python -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()')"
    redis-server --daemonize yes --bind 127.0.0.1 --port "$port" --save "" --appendonly no \
        --dir "$redis_tmp" --pidfile "$redis_tmp/redis.pid" --logfile "$redis_tmp/redis.log" </dev/null >/dev/null
    for _ in $(seq 1 100); do
        if [ -s "$redis_tmp/redis.pid" ] && redis_answers 127.0.0.1 "$port"; then
            break
        fi
        sleep 0.1
    done
    if [ -s "$redis_tmp/redis.pid" ]; then
        redis_pid="$(cat "$redis_tmp/redis.pid")"
    fi
    if redis_answers 127.0.0.1 "$port"; then
        export RPSP_TEST_REDIS_URL="redis://127.0.0.1:$port/0"
        rpsp_log "started a private redis-server (pid $redis_pid) on 127.0.0.1:$port"
    else
        rpsp_log "warning: the private redis-server did not start; tests that need Redis will be skipped"
        cat "$redis_tmp/redis.log" >&2 2>/dev/null || true
    fi
else
    rpsp_log "warning: no redis-server; tests that need Redis will be skipped"
fi

# --- Numba's cache, once -----------------------------------------------------------------------------
# compile every kernel into numba's on-disk cache before the tests start worker, API and pool processes in
# parallel: each would otherwise compile the same kernels at once (minutes on 2 cores, past the tests'
# start-up timeouts)
t_warm=$(date +%s)
python -c "from rpsp._fast._warmup import warmup; warmup()"
rpsp_log "numerical kernels compiled or loaded in $(( $(date +%s) - t_warm )) s"

# --- Tests -----------------------------------------------------------------------------------------------
set +e
python -m pytest --durations=25 "$@" </dev/null
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    rpsp_log "error: no test ran (pytest exit code 5): that counts as a failure"
    exit 1
fi
exit "$rc"
