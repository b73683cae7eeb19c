#!/usr/bin/env bash
# Analyse a bag: peak, RMS, EN 1990 A2 filtered peak and pass/fail, dominant frequencies per
# accelerometer; plots, comparison of two bags, CSV export:
#   scripts/analyse.sh BAG [--compare BAG2] [--plots DIR] [--csv DIR] [--f1 HZ --f3 HZ] ...
# See docs/recording.md.
# DDS stays on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE is set otherwise; ROS_DOMAIN_ID as set
# (scripts/env.sh defaults it to 42, as the twin's scripts do).
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
ttbi_keep_caller_range
ttbi_use_work_tree ttbi_record
exec python -m ttbi_record.analyse "$@"
