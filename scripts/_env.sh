# shellcheck shell=bash
# Shared by scripts/test.sh and scripts/serve.sh (sourced, not run).
#
# Puts the project's Python environment on PATH:
#   - when no virtualenv is active (VIRTUAL_ENV unset), create ./.venv at the repo root if needed and
#     activate it;
#   - install the project editable with its dev extras (`pip install -e ".[dev]"`), quietly; pip's output is
#     shown only when it fails. The install is skipped when pyproject.toml has not changed since the last
#     successful install into this environment, or when RPSP_SKIP_INSTALL=1.
# Defines RPSP_ROOT (the repository root). Works with no stdin and no terminal.

RPSP_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export RPSP_ROOT
export PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_INPUT=1

rpsp_log() { printf '[rpsp] %s\n' "$*" >&2; }

rpsp_find_python() {
    local candidate
    for candidate in "${PYTHON:-}" python3 python; do
        [ -n "$candidate" ] || continue
        if command -v "$candidate" >/dev/null 2>&1 &&
            "$candidate" -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null; then
            command -v "$candidate"
            return 0
        fi
    done
    return 1
}

rpsp_setup_venv() {
    if [ -n "${VIRTUAL_ENV:-}" ]; then
        rpsp_log "using the active virtualenv $VIRTUAL_ENV"
        return 0
    fi
    local venv="$RPSP_ROOT/.venv"
    if [ ! -x "$venv/bin/python" ]; then
        local py
        if ! py="$(rpsp_find_python)"; then
            rpsp_log "error: Python >= 3.10 not found (set PYTHON=/path/to/python3)"
            return 1
        fi
        rpsp_log "creating $venv with $py"
        if ! "$py" -m venv "$venv"; then
            rpsp_log "error: '$py -m venv' failed (on Debian/Ubuntu: apt-get install python3-venv)"
            return 1
        fi
    fi
    # shellcheck disable=SC1091
    source "$venv/bin/activate"
}

rpsp_pip_progress() { # reads pip's output on stdin, prints a progress line now and then on stderr
    local line n=0 start=$SECONDS
    while IFS= read -r line; do
        case "$line" in
            Collecting\ *)
                n=$((n + 1))
                if [ $((n % 10)) -eq 1 ]; then
                    rpsp_log "  collecting packages: $n so far (${line#Collecting }, $((SECONDS - start)) s)"
                fi ;;
            Installing\ collected\ packages*) rpsp_log "  installing $n packages ($((SECONDS - start)) s) ..." ;;
            Successfully\ installed*) rpsp_log "  installed ($((SECONDS - start)) s)" ;;
        esac
    done
}

rpsp_install_project() {
    if [ "${RPSP_SKIP_INSTALL:-}" = 1 ]; then
        return 0
    fi
    local stamp="$VIRTUAL_ENV/.rpsp-install-stamp"
    local want
    want="$(cd "$RPSP_ROOT" && python - <<'EOF'
import hashlib, pathlib, sys
print(hashlib.sha256(pathlib.Path("pyproject.toml").read_bytes()).hexdigest() + " " + str(pathlib.Path.cwd()) + " " + sys.version)
EOF
)"
    if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && command -v rpsp >/dev/null 2>&1; then
        return 0
    fi
    rpsp_log "installing the project and its dev dependencies (pip install -e \".[dev]\"; ~2 min the first time) ..."
    local log
    log="$(mktemp "${TMPDIR:-/tmp}/rpsp-pip.XXXXXX")"
    # progress: one line per 10 packages pip collects, then the install step; pip's whole output is kept in
    # $log and shown only if it fails
    if ! (cd "$RPSP_ROOT" && python -m pip install --progress-bar off -e ".[dev]" 2>&1 | tee "$log" |
        rpsp_pip_progress; exit "${PIPESTATUS[0]}"); then
        cat "$log" >&2
        rm -f "$log"
        rpsp_log "error: pip install -e \".[dev]\" failed (output above)"
        return 1
    fi
    rm -f "$log"
    printf '%s' "$want" >"$stamp"
}

rpsp_setup_venv
rpsp_install_project
