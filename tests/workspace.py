"""Where the tests import the project's Python packages from, in-process and in child processes.

From the colcon build folders ``ros2_ws/build/<package>`` (what ``scripts/env.sh`` puts on
PYTHONPATH): ``colcon build --symlink-install`` links each package's module folder there from
``ros2_ws/src``, so they hold the work tree's code, and the nodes of the twin import from
there. The tests must use the same paths as the nodes and as ``scripts/setup.sh``'s kernel
warm-up: numba keys its cache by the path a module was imported from, and a node that imported
a kernel module from another path would compile it inside its first service call and miss
the coordinator's call timeout.
"""

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
WORKSPACE = REPO_ROOT / "ros2_ws"


def package_dirs() -> list:
    """The build folders of the workspace's Python packages (those with a setup.py)."""
    dirs = []
    for source in sorted((WORKSPACE / "src").iterdir()):
        if not (source / "setup.py").is_file():
            continue
        built = WORKSPACE / "build" / source.name
        if not (built / source.name).is_dir():
            raise RuntimeError(f"{built / source.name} is missing: run scripts/setup.sh (or scripts/test.sh, "
                               f"which runs it) so that colcon links the package {source.name} into the build")
        dirs.append(str(built))
    return dirs


def child_env(**overrides: str) -> dict:
    """The environment for a child process: this process's, with the package build folders first
    on PYTHONPATH (without repeating them), and ``overrides`` on top."""
    env = dict(os.environ)
    dirs = package_dirs()
    env["PYTHONPATH"] = os.pathsep.join(dirs + [p for p in env.get("PYTHONPATH", "").split(os.pathsep)
                                                if p and p not in dirs])
    env.update(overrides)
    return env
