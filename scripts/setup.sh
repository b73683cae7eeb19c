#!/usr/bin/env bash
# Set up the TTBI development environment, idempotently:
#   1. .venv (Python 3.11) in the repo root, if missing or broken;
#   2. pip install -r requirements.txt (skipped while .venv/.requirements.sha256 matches);
#      with --browser (scripts/test.sh passes it): Debian's chromium for the dashboard's browser
#      tests (skipped when installed; the twin and the studies do not need it);
#   3. rewrite the build-host Python paths in the ROS message wheels' exported CMake files;
#   4. colcon build --symlink-install in ros2_ws (skipped while nothing under ros2_ws/src changed);
#   5. compile the numba kernels into .venv/numba-cache (skipped while no kernel module changed).
# One line per stage, and from a long stage (pip, apt, colcon, numba) a line every 10 s in its first
# minute, then every 30 s, saying what it is doing; on failure says what failed and where the log is.
# Environment: PYTHON (interpreter for a new venv, default python3), TTBI_FORCE_BUILD=1 (rebuild).
set -euo pipefail

WANT_BROWSER=0
for arg in "$@"; do
    case "$arg" in
        --browser) WANT_BROWSER=1 ;;
        -h|--help) sed -n '2,11p' "$0"; echo "usage: scripts/setup.sh [--browser]"; exit 0 ;;
        *) echo "setup: unknown argument: $arg (allowed: --browser)" >&2; exit 2 ;;
    esac
done

REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$REPO_ROOT/.venv"
WS="$REPO_ROOT/ros2_ws"
LOG_DIR="$VENV/setup-logs"
REQ="$REPO_ROOT/requirements.txt"
PYTHON="${PYTHON:-python3}"
REQ_STAMP="$VENV/.requirements.sha256"
BUILD_STAMP="$WS/install/.ttbi-src.sha256"

say() { printf 'setup: %s\n' "$*"; }
fail() {
    # fail MESSAGE [LOG]
    printf 'setup: FAILED: %s\n' "$1" >&2
    if [ -n "${2:-}" ] && [ -f "$2" ]; then
        printf 'setup: log: %s (last lines below)\n' "$2" >&2
        tail -n 25 "$2" | sed 's/^/    /' >&2
    fi
    exit 1
}
# One set-up at a time per checkout (two test runs started together would build into the same
# venv and workspace): the second waits for the first, then finds everything up to date.
exec 9>"$REPO_ROOT/.setup.lock"
if ! flock -n 9; then
    say "waiting for another set-up of this checkout to finish"
    flock 9
fi

# with_heartbeat LABEL LOG COMMAND...: runs COMMAND with its output in LOG and, while it runs (every
# 10 s in the first minute, then every 30 s), prints "setup: LABEL: still running (N s): <the log's
# last line>", so that a long stage on a busy machine is not silent. Returns COMMAND's exit status.
with_heartbeat() {
    local label="$1" log="$2" pid rc waited=0 last
    shift 2
    "$@" >"$log" 2>&1 &
    pid=$!
    while kill -0 "$pid" 2>/dev/null; do
        sleep 1
        waited=$((waited + 1))
        # every 10 s in the first minute, then every 30 s
        if { [ $((waited % 30)) -eq 0 ] || { [ "$waited" -le 60 ] && [ $((waited % 10)) -eq 0 ]; }; } &&
            kill -0 "$pid" 2>/dev/null; then
            last="$(tail -n 1 "$log" 2>/dev/null | tr -d '\r' | cut -c1-110)"
            printf 'setup: %s: still running (%d s)%s\n' "$label" "$waited" "${last:+: $last}" >&3
        fi
    done
    wait "$pid"; rc=$?
    return "$rc"
}

# pip on this machine warns about every missing local index location: drop those lines.
filter_pip() { grep -v -E "^WARNING: Location '?file:///opt/pypi[^ ]* is ignored" || true; }

# apt-get ARGS...: waits up to 600 s for the apt/dpkg lock held by another apt, and prints one line
# on set-up's stderr (fd 3) while it waits; apt's own output goes where the caller sends it.
apt_get() {
    local said=0 out pid rc
    out="$(mktemp)"
    apt-get -o DPkg::Lock::Timeout=600 "$@" >"$out" 2>&1 &
    pid=$!
    while kill -0 "$pid" 2>/dev/null; do
        if [ "$said" = 0 ] && grep -q -E 'Waiting for cache lock|Could not get lock' "$out"; then
            said=1
            printf 'setup: waiting for the apt lock (another apt or dpkg holds it; up to 600 s)%s\n' \
                "$(grep -m1 -o -E 'held by process [0-9]+( \([^)]*\))?' "$out" | sed 's/^/: /')" >&3
        fi
        sleep 1
    done
    wait "$pid"; rc=$?
    cat "$out"; rm -f "$out"
    return "$rc"
}
exec 3>&2

# --- 1. virtual environment -------------------------------------------------------------------
venv_ok() {
    [ -x "$VENV/bin/python" ] &&
        "$VENV/bin/python" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)' 2>/dev/null
}
if ! venv_ok; then
    "$PYTHON" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)' 2>/dev/null ||
        fail "$PYTHON is not Python 3.11 (set PYTHON=/path/to/python3.11)"
    rm -rf "$VENV"
    "$PYTHON" -m venv "$VENV" || fail "could not create $VENV with $PYTHON"
    say "venv: created $VENV ($("$VENV/bin/python" -V 2>&1))"
else
    say "venv: ok ($("$VENV/bin/python" -V 2>&1))"
fi
mkdir -p "$LOG_DIR"

# Use the venv for everything below (same effect as activating it).
export VIRTUAL_ENV="$VENV"
export PATH="$VENV/bin:$PATH"
unset PYTHONHOME || true
export PIP_DISABLE_PIP_VERSION_CHECK=1

# --- 2. requirements ----------------------------------------------------------------------------
req_hash="$(sha256sum "$REQ" | cut -d' ' -f1)"
if [ -f "$REQ_STAMP" ] && [ "$(cat "$REQ_STAMP")" = "$req_hash" ]; then
    say "requirements: up to date"
else
    log="$LOG_DIR/pip-install.log"
    start=$SECONDS
    rm -f "$REQ_STAMP"
    say "requirements: installing (pip install -r requirements.txt; several minutes on a new venv)"
    pip_install() { "$VENV/bin/python" -m pip install --no-input --progress-bar off -r "$REQ" 2>&1 | filter_pip; }
    if ! with_heartbeat "requirements" "$log" pip_install; then
        fail "pip install -r requirements.txt" "$log"
    fi
    printf '%s\n' "$req_hash" >"$REQ_STAMP"
    say "requirements: installed ($((SECONDS - start)) s, log $log)"
fi

# --- 2b. a real browser for the dashboard tests: Debian's chromium (no browser download) -----------
if [ "$WANT_BROWSER" = 0 ]; then
    :   # only the browser tests need it (scripts/test.sh asks with --browser)
elif command -v chromium >/dev/null 2>&1; then
    say "chromium: ok"
elif [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    log="$LOG_DIR/apt-chromium.log"
    start=$SECONDS
    # Another apt or dpkg (unattended upgrades, a second set-up) may hold the dpkg lock: apt waits
    # for it up to 10 min (DPkg::Lock::Timeout), and apt_get says so while it waits.
    say "chromium: installing (apt-get install chromium, for the dashboard's browser tests)"
    apt_chromium() { apt_get update && DEBIAN_FRONTEND=noninteractive apt_get install -y --no-install-recommends chromium; }
    if ! with_heartbeat "chromium" "$log" apt_chromium; then
        fail "apt-get install chromium (needed by the dashboard's browser tests)" "$log"
    fi
    say "chromium: installed ($((SECONDS - start)) s, log $log)"
else
    say "chromium: missing (not root: 'apt-get install chromium' for the dashboard's browser tests)"
fi

# --- 3. build-host paths in the message wheels' CMake exports ------------------------------------
py_include="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
np_include="$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')"
[ -d "$py_include" ] || fail "Python include dir $py_include does not exist (Python headers missing)"
[ -d "$np_include" ] || fail "numpy include dir $np_include does not exist"
old_py='/opt/python/cp311-cp311/include/python3.11'
old_np='/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'
mapfile -t cmake_files < <(grep -rlF -e "$old_py" -e "$old_np" "$VENV/share" --include='*.cmake' 2>/dev/null || true)
if [ "${#cmake_files[@]}" -gt 0 ]; then
    # '|' as the sed delimiter: none of the paths contains one.
    sed -i -e "s|$old_py|$py_include|g" -e "s|$old_np|$np_include|g" "${cmake_files[@]}" ||
        fail "rewriting build-host paths in ${#cmake_files[@]} CMake files"
    say "cmake paths: rewrote ${#cmake_files[@]} files"
else
    say "cmake paths: ok"
fi

# --- 4. colcon build ----------------------------------------------------------------------------
export AMENT_PREFIX_PATH="$VENV"
export CMAKE_PREFIX_PATH="$VENV"
unset COLCON_PREFIX_PATH || true

# Hash of what the build depends on under ros2_ws/src: the list of all files, and the contents of
# all of them except the modules of ament_python packages (dirs with a setup.py), which
# --symlink-install links into place, so editing one needs no rebuild (adding one does).
src_hash="$(
    "$VENV/bin/python" - "$WS/src" "$req_hash" <<'PY'
import hashlib, os, sys
root, req_hash = sys.argv[1], sys.argv[2]
skip_dirs = {"__pycache__", ".pytest_cache", ".mypy_cache", ".git"}
h = hashlib.sha256(("requirements " + req_hash + "\n").encode())
for dirpath, dirnames, filenames in os.walk(root):
    dirnames[:] = sorted(d for d in dirnames if d not in skip_dirs and not d.endswith(".egg-info"))
    rel_dir = os.path.relpath(dirpath, root)
    parts = [] if rel_dir == "." else rel_dir.split(os.sep)
    live_python = len(parts) >= 2 and os.path.isfile(os.path.join(root, parts[0], "setup.py"))
    for name in sorted(filenames):
        if name.endswith((".pyc", ".swp", "~")):
            continue
        path = os.path.join(dirpath, name)
        h.update(os.path.join(rel_dir, name).encode() + b"\0")
        if live_python and name.endswith(".py"):
            continue
        try:
            with open(path, "rb") as f:
                h.update(hashlib.sha256(f.read()).digest())
        except OSError:
            pass
print(h.hexdigest())
PY
)" || fail "hashing $WS/src"
if [ -z "${TTBI_FORCE_BUILD:-}" ] && [ -f "$BUILD_STAMP" ] && [ -f "$WS/install/setup.bash" ] &&
    [ "$(cat "$BUILD_STAMP")" = "$src_hash" ]; then
    say "colcon build: up to date"
else
    log="$LOG_DIR/colcon-build.log"
    start=$SECONDS
    rm -f "$BUILD_STAMP"
    say "colcon build: building the workspace's packages"
    colcon_build() {
        cd "$WS" && colcon build --symlink-install --event-handlers console_cohesion+ \
            --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF
    }
    if ! with_heartbeat "colcon build" "$log" colcon_build; then
        fail "colcon build in $WS (per-package logs under $WS/log/latest_build/)" "$log"
    fi
    printf '%s\n' "$src_hash" >"$BUILD_STAMP"
    say "colcon build: built $(grep -c '^Finished <<<' "$log" || true) packages ($((SECONDS - start)) s, log $log)"
fi

# --- 5. numba kernels -----------------------------------------------------------------------------
# Compile the STM kernels and the finder's comb into the cache (NUMBA_CACHE_DIR, default
# .venv/numba-cache) once, so no node or study case compiles them in its first step
# (ttbi_contact/runner/warm_kernels.py, ttbi_inspect/estimator/comb_kernel.py); again only
# when a module with a kernel, numba, numpy or Python changed (after editing a kernel module,
# run scripts/setup.sh before timing anything, or a caller may still hold the old callee).
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$VENV/numba-cache}"
kernel_hash="$(
    cd "$WS/src" && {
        "$VENV/bin/python" -c "import sys, numba, numpy; print(sys.version, numba.__version__, numpy.__version__)"
        echo "$NUMBA_CACHE_DIR"
        grep -rlE --include='*.py' 'njit|REORDER_SUMS' . | sort | xargs sha256sum
    } | sha256sum | cut -d' ' -f1
)" || fail "hashing the numba kernel modules"
KERNEL_STAMP="$NUMBA_CACHE_DIR/.ttbi-kernels.sha256"
if [ -z "${TTBI_FORCE_BUILD:-}" ] && [ -f "$KERNEL_STAMP" ] && [ "$(cat "$KERNEL_STAMP")" = "$kernel_hash" ]; then
    say "numba kernels: up to date"
else
    log="$LOG_DIR/numba-kernels.log"
    start=$SECONDS
    # Start from an empty cache: numba checks a cached kernel against its own file only, not
    # against the kernels of other files compiled into it (stm_iteration calls contact_model's).
    # Only this project's entries (one folder per package, ttbi_*): the folder may be shared.
    mkdir -p "$NUMBA_CACHE_DIR"
    rm -rf "$NUMBA_CACHE_DIR"/ttbi_*
    say "numba kernels: compiling (python -m ttbi_contact.runner.warm_kernels; python -m ttbi_inspect.estimator.comb_kernel)"
    if ! with_heartbeat "numba kernels" "$log" bash -c 'source "$1/scripts/env.sh" && python -m ttbi_contact.runner.warm_kernels && python -m ttbi_inspect.estimator.comb_kernel' _ "$REPO_ROOT"; then
        fail "compiling the numba kernels (python -m ttbi_contact.runner.warm_kernels; python -m ttbi_inspect.estimator.comb_kernel)" "$log"
    fi
    printf '%s\n' "$kernel_hash" >"$KERNEL_STAMP"
    say "numba kernels: compiled ($((SECONDS - start)) s, log $log)"
fi
