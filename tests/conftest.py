"""Test set-up: import the project's packages from the paths the nodes use (tests/workspace.py)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from workspace import package_dirs  # noqa: E402

for package_dir in reversed(package_dirs()):
    if package_dir in sys.path:
        sys.path.remove(package_dir)
    sys.path.insert(0, package_dir)
