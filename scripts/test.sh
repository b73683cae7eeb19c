#!/usr/bin/env bash
# Set up (idempotent), then run the test suite: scripts/test.sh [pytest args...]
# The exit code is pytest's; "no tests collected" (pytest exit 5) counts as a failure.
# Tiers are pytest markers (pytest.ini): physics, ros, browser, slow; e.g. the physics tier
# without its slow tests, about a minute: scripts/test.sh -m "physics and not slow".
set -euo pipefail

REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO_ROOT"

bash "$REPO_ROOT/scripts/setup.sh" --browser     # chromium too, for the dashboard's browser tests
# shellcheck disable=SC1091
source "$REPO_ROOT/scripts/env.sh"

# Run tests/ unless a test path (file, dir or node id) is among the arguments.
has_path=0
for arg in "$@"; do
    case "$arg" in -*) continue ;; esac
    if [ -e "${arg%%::*}" ]; then has_path=1; fi
done
if [ "$has_path" -eq 0 ]; then
    set -- tests "$@"
fi
rc=0
# --durations: the slowest tests are listed at the end, to keep the run short (tests/conftest.py
# starts the files with a slow test first).
python -m pytest -q -n 2 --dist loadfile --durations=25 "$@" || rc=$?
if [ "$rc" -eq 5 ]; then
    echo "test.sh: pytest collected no tests: counted as a failure" >&2
    exit 1
fi
exit "$rc"
