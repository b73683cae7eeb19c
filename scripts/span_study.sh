#!/usr/bin/env bash
# The paper's future work, one command (span_study; docs/studies.md):
#   scripts/span_study.sh [--output DIR] [--quick] [--workers N | --scheduler tcp://HOST:PORT | --serial] [--quiet]
# Exit status: 0 every case ran, 1 some case failed, 2 bad input, 130 interrupted (a rerun continues).
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
ttbi_use_work_tree ttbi_studies
exec python -m ttbi_studies.span_study "$@"
