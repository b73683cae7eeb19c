#!/usr/bin/env bash
# Is there a rail surface spot irregularity, where and how deep, from a bag of deck accelerations,
# or from many bags of one bridge (or folders of bags): a row per pass, fused, the depth's trend
# (docs/inspect.md, "Many passes: the command"):
#   scripts/inspect.sh BAG [BAG ...] [--scenario S | --speed-kmh V --axles=X0,X1,... --span-m L]
#                      [--model MODEL.json | --build-model [--workers N]] [--no-refine] [--json OUT]
#                      [--report DIR [--overwrite]]
# Exit status: 0 (a verdict was printed, defect or not), 2 bad input (no accelerometer topics,
# one station only, a sample rate below 500 Hz, a bad scenario, a scenario no finder model was
# made for; for many bags: bags of different bridges, or none that could be inspected).
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"
exec python -m ttbi_inspect.inspect_bags "$@"
