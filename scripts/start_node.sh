#!/usr/bin/env bash
# Start one node of the twin on its own (e.g. each on another host of one DDS domain):
#   scripts/start_node.sh vehicle|track_bridge|coordinator SCENARIO.yaml [-p name:=value ...]
# Every node must get the same scenario file (the coordinator checks its hash at start).
# Set ROS_DOMAIN_ID for the domain; ROS_AUTOMATIC_DISCOVERY_RANGE defaults to LOCALHOST here,
# export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET yourself to reach other hosts.
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ $# -lt 2 ]; then
    echo "usage: $0 vehicle|track_bridge|coordinator SCENARIO.yaml [-p name:=value ...]" >&2
    exit 2
fi
kind="$1"; scenario="$2"; shift 2
case "$kind" in
    vehicle) module=ttbi_vehicle.vehicle_node ;;
    track_bridge) module=ttbi_bridge.track_bridge_node ;;
    coordinator) module=ttbi_twin.coordinator_node ;;
    *) echo "$0: unknown node '$kind' (vehicle, track_bridge or coordinator)" >&2; exit 2 ;;
esac
[ -f "$scenario" ] || { echo "$0: scenario file '$scenario' not found" >&2; exit 2; }
scenario="$(cd "$(dirname "$scenario")" && pwd)/$(basename "$scenario")"
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
ttbi_keep_caller_range
extra=()
for arg in "$@"; do extra+=("$arg"); done
exec python -m "$module" --ros-args -p "scenario:=$scenario" "${extra[@]}"
