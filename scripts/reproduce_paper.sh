#!/usr/bin/env bash
# Reproduce the paper's figures 6 and 8-14 on two bridge families, with a contact-model ablation, and
# write a finding-by-finding report (docs/studies.md):
#   scripts/reproduce_paper.sh [--output DIR] [--quick] [--workers N | --scheduler ADDR | --serial]
# Default output folder: output/paper (quick: output/paper-quick). A rerun skips finished cases.
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
ttbi_use_work_tree ttbi_studies
has_output=0
quick=0
for arg in "$@"; do
    case "$arg" in --output|-o|--output=*) has_output=1 ;; --quick) quick=1 ;; esac
done
if [ "$has_output" -eq 0 ]; then
    if [ "$quick" -eq 1 ]; then set -- --output output/paper-quick "$@"; else set -- --output output/paper "$@"; fi
fi
exec python -m ttbi_studies.reproduce_paper "$@"
