"""Test set-up: import the project's packages from the paths the nodes use (tests/workspace.py)."""

import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from workspace import package_dirs  # noqa: E402

for package_dir in reversed(package_dirs()):
    if package_dir in sys.path:
        sys.path.remove(package_dir)
    sys.path.insert(0, package_dir)


import pytest  # noqa: E402

# The finder's model cache (ttbi_inspect.model.store, $TTBI_FINDER_MODELS) is a fresh folder of the
# test run's, for this process and the commands it starts: models built on this machine before
# never change what a test sees.
_FINDER_MODELS = tempfile.mkdtemp(prefix="ttbi-finder-models-")
os.environ["TTBI_FINDER_MODELS"] = _FINDER_MODELS
atexit.register(shutil.rmtree, _FINDER_MODELS, True)

from ros_processes import Processes, release_domains  # noqa: E402


@pytest.fixture(autouse=True)
def _ros_domains_of_the_test():
    """Give back the ROS domain ids a test reserved (ros_processes.DomainIds) when it ends.

    Autouse fixtures are set up before the test's other fixtures, so this teardown runs after
    theirs: after the processes a test started on those domains have been stopped."""
    yield
    release_domains()


@pytest.fixture
def procs(tmp_path):
    """The processes a test starts (ros_processes.Processes), stopped by PID when it ends."""
    p = Processes(tmp_path)
    try:
        yield p
    finally:
        p.stop_all()


BROWSER_FIXTURES = {"browser", "page"}
"""Fixtures that start chromium (tests/test_dashboard.py): a test using one is marked browser."""


def pytest_collection_modifyitems(config, items):
    """Hold the test tiers (pytest.ini) to what the tests do: a test that drives the browser is
    marked browser, and no test is in the physics tier and in the ros or browser tier at once;
    then put the files with a slow test first."""
    wrong = []
    for item in items:
        marks = {m.name for m in item.iter_markers()}
        if BROWSER_FIXTURES & set(getattr(item, "fixturenames", ())) and "browser" not in marks:
            wrong.append(f"{item.nodeid}: uses the browser but is not marked browser")
        if "physics" in marks and marks & {"ros", "browser"}:
            wrong.append(f"{item.nodeid}: marked physics and {' and '.join(sorted(marks & {'ros', 'browser'}))}")
    if wrong:
        raise pytest.UsageError("test tiers (pytest.ini markers):\n" + "\n".join(wrong))
    # The files with a slow test first (each file's tests in their order): scripts/test.sh hands
    # whole files to two workers, and a long file taken last would leave one worker idle.
    slow_files = {item.nodeid.split("::")[0] for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.nodeid.split("::")[0] not in slow_files)
