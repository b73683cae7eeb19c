# Source me (bash): `source scripts/env.sh`, after scripts/setup.sh has run once.
# Activates .venv, sources the colcon install of ros2_ws, keeps DDS on this machine and sets a
# default ROS_DOMAIN_ID. Safe for callers running with `set -u` (and `set -e`).

_ttbi_repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# The caller's discovery range before this file sets LOCALHOST (ttbi_keep_caller_range restores it).
TTBI_CALLER_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

# The venv's activate script and colcon's setup.bash are not written for `set -u`:
# switch nounset off while sourcing them and restore the caller's setting afterwards.
case "$-" in *u*) _ttbi_had_nounset=1 ;; *) _ttbi_had_nounset=0 ;; esac
set +u

if [ -f "$_ttbi_repo_root/.venv/bin/activate" ]; then
    # shellcheck disable=SC1091
    . "$_ttbi_repo_root/.venv/bin/activate"
else
    echo "env.sh: $_ttbi_repo_root/.venv missing: run scripts/setup.sh first" >&2
fi

# The ROS wheels live in the venv prefix; the workspace overlays it.
case ":${AMENT_PREFIX_PATH:-}:" in *":$_ttbi_repo_root/.venv:"*) ;; *)
    export AMENT_PREFIX_PATH="$_ttbi_repo_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
case ":${CMAKE_PREFIX_PATH:-}:" in *":$_ttbi_repo_root/.venv:"*) ;; *)
    export CMAKE_PREFIX_PATH="$_ttbi_repo_root/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac

if [ -f "$_ttbi_repo_root/ros2_ws/install/setup.bash" ]; then
    # shellcheck disable=SC1091
    . "$_ttbi_repo_root/ros2_ws/install/setup.bash"
else
    echo "env.sh: $_ttbi_repo_root/ros2_ws/install missing: run scripts/setup.sh first" >&2
fi

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export TTBI_FASTDDS_LOCALHOST_PROFILE="$_ttbi_repo_root/scripts/fastdds_localhost.xml"

# ttbi_dds_profile: with LOCALHOST discovery, Fast DDS gets scripts/fastdds_localhost.xml (UDP on
# 127.0.0.1 and shared memory only: its receive sockets bind to 127.0.0.1, not 0.0.0.0); with
# another range it is taken away again. A profile file of the caller's own is never touched.
# Scripts that keep a caller's ROS_AUTOMATIC_DISCOVERY_RANGE call it again after setting it.
ttbi_dds_profile() {
    local ours="$TTBI_FASTDDS_LOCALHOST_PROFILE"
    local a="${FASTDDS_DEFAULT_PROFILES_FILE:-}" b="${FASTRTPS_DEFAULT_PROFILES_FILE:-}"
    if [ "${ROS_AUTOMATIC_DISCOVERY_RANGE:-}" = LOCALHOST ]; then
        if { [ -z "$a" ] || [ "$a" = "$ours" ]; } && { [ -z "$b" ] || [ "$b" = "$ours" ]; }; then
            export FASTDDS_DEFAULT_PROFILES_FILE="$ours" FASTRTPS_DEFAULT_PROFILES_FILE="$ours"
        fi
    else
        [ "$a" != "$ours" ] || unset FASTDDS_DEFAULT_PROFILES_FILE
        [ "$b" != "$ours" ] || unset FASTRTPS_DEFAULT_PROFILES_FILE
    fi
}
ttbi_dds_profile

# ttbi_keep_caller_range: for the tools that may talk to other hosts (record, play, analyse, a
# single node): DDS discovery as the caller had set it before sourcing this file (LOCALHOST if
# unset), with the Fast DDS profile to match.
ttbi_keep_caller_range() {
    export ROS_AUTOMATIC_DISCOVERY_RANGE="$TTBI_CALLER_DISCOVERY_RANGE"
    ttbi_dds_profile
}

# ttbi_use_work_tree MODULE: if MODULE does not import from the colcon install (a package added
# since the last scripts/setup.sh), put every workspace package's source folder on PYTHONPATH.
ttbi_use_work_tree() {
    local pkg
    python -c "import $1" 2>/dev/null && return 0
    for pkg in "$TTBI_REPO_ROOT"/ros2_ws/src/*/; do
        [ -f "$pkg/setup.py" ] && PYTHONPATH="${pkg%/}${PYTHONPATH:+:$PYTHONPATH}"
    done
    export PYTHONPATH
}
export TTBI_REPO_ROOT="$_ttbi_repo_root"
# Compiled kernels (numba) are cached here, once per machine, for every process of the project.
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$_ttbi_repo_root/.venv/numba-cache}"

if [ "$_ttbi_had_nounset" = 1 ]; then set -u; fi
unset _ttbi_had_nounset _ttbi_repo_root
