#!/usr/bin/env bash
# The EN 1991-2 6.4.6 dynamic check of a bridge with the HSLM-A trains, on Dask (docs/assessment.md):
#   scripts/assess.sh SCENARIO --line-speed KMH [--trains A1-A10] [--start-speed KMH] [--output DIR]
#                     [--workers N | --scheduler tcp://HOST:PORT | --serial] [--interaction-damping]
#                     [--keep-track-lengths] [--quiet]
# Exit status: 0 every case ran (the verdict is printed), 1 some case failed, 2 bad input,
# 130 interrupted (a rerun into the same output folder continues).
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
ttbi_use_work_tree ttbi_studies
exec python -m ttbi_studies.assess "$@"
