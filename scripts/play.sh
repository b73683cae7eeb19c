#!/usr/bin/env bash
# Replay a ROS 2 MCAP bag (rosbag2 folder or .mcap) with its timing and /clock:
#   scripts/play.sh BAG [--rate X] [--topics PATTERN ...] [--start-offset S] [--loop] ...
# See docs/recording.md.
# DDS stays on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE is set otherwise; ROS_DOMAIN_ID as set
# (scripts/env.sh defaults it to 42, as the twin's scripts do).
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
ttbi_keep_caller_range
ttbi_use_work_tree ttbi_record
exec python -m ttbi_record.player "$@"
