#!/usr/bin/env bash
# Run a parameter sweep of the TTBI simulation on Dask (docs/studies.md):
#   scripts/sweep.sh SWEEP.yaml [--output DIR] [--workers N | --scheduler tcp://HOST:PORT | --serial]
#                    [--retry-failed] [--dashboard] [--check] [--quiet]
# Exit status: 0 all cases done, 1 some case failed, 2 invalid sweep file, 130 interrupted.
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
ttbi_use_work_tree ttbi_studies
exec python -m ttbi_studies.sweep "$@"
