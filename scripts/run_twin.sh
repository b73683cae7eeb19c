#!/usr/bin/env bash
# The main job: run the digital twin (vehicle, track-bridge and coordinator nodes in three
# processes over ROS 2) on a scenario, setting up what is missing first.
#   scripts/run_twin.sh [SCENARIO.yaml | bundled-name] [--output DIR] [--pace X] [--domain-id N]
# Default: the paper's base model (16 m bridge, three cars, 140 km/h, RSSI at the quarter point).
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$REPO_ROOT/scripts/setup.sh" >&2
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exec python -m ttbi_twin.twin "$@"
