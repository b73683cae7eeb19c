#!/usr/bin/env bash
# Record the twin's topics (default /ttbi/** and /clock) into a rosbag2/MCAP bag:
#   scripts/record.sh [-o BAG] [--topics PATTERN ...] [--compression zstd|lz4|none] [--duration S] ...
# Ctrl-C (or SIGTERM) finalises the bag; it prints where the bag went. See docs/recording.md.
# DDS stays on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE is set otherwise; ROS_DOMAIN_ID as set
# (scripts/env.sh defaults it to 42, as the twin's scripts do).
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
ttbi_keep_caller_range
ttbi_use_work_tree ttbi_record
exec python -m ttbi_record.recorder "$@"
