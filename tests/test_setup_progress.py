"""scripts/setup.sh is not silent in a long stage, and installs chromium only when asked.

with_heartbeat is taken from scripts/setup.sh as it is and run with a stand-in ``sleep`` that
counts the heartbeat's one-second ticks without waiting them out, so the test needs no wall clock:
the stage under test ends when the stand-in has ticked 75 times (75 "seconds")."""

import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SETUP = REPO / "scripts" / "setup.sh"


def heartbeat_function() -> str:
    match = re.search(r"^with_heartbeat\(\) \{\n.*?^\}\n", SETUP.read_text(), flags=re.S | re.M)
    assert match, "scripts/setup.sh defines no with_heartbeat function"
    return match.group(0)


def run_stage(tmp_path: Path, stage_exit: int = 0, ticks: int = 75, label: str = "requirements"):
    """with_heartbeat around a stage that prints a line, waits for the ``ticks``-th tick of the
    stand-in sleep, and exits with ``stage_exit``: (bash's result, the lines set-up said)."""
    released = tmp_path / "released"
    (tmp_path / "fn.sh").write_text(heartbeat_function())
    script = f"""
        n=0
        sleep() {{ n=$((n + 1)); [ "$n" -ge {ticks} ] && touch {released}; }}
        stage() {{ echo "Collecting numpy"; while [ ! -e {released} ]; do command sleep 0.01; done; exit {stage_exit}; }}
        source {tmp_path / 'fn.sh'}
        exec 3>{tmp_path / 'said'}
        with_heartbeat "{label}" {tmp_path / 'stage.log'} stage
        echo "rc=$?"
    """
    p = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=120)
    return p, (tmp_path / "said").read_text().splitlines()


def test_a_long_stage_says_every_10_s_then_every_30_s_what_it_does(tmp_path):
    p, said = run_stage(tmp_path)
    assert p.stdout.strip() == "rc=0", p.stderr
    # the stage ended at tick 75: after 60 s the next line would have come at 90 s
    assert said == [f"setup: requirements: still running ({n} s): Collecting numpy" for n in (10, 20, 30, 40, 50, 60)]
    assert (tmp_path / "stage.log").read_text() == "Collecting numpy\n"


def test_the_stage_status_is_passed_on(tmp_path):
    p, _ = run_stage(tmp_path, stage_exit=3)
    assert p.stdout.strip() == "rc=3", p.stderr


def test_after_the_first_minute_a_line_every_30_s(tmp_path):
    p, said = run_stage(tmp_path, ticks=125, label="colcon build")
    assert p.stdout.strip() == "rc=0", p.stderr
    assert all(line.startswith("setup: colcon build: still running (") for line in said)
    seconds = [int(re.search(r"\((\d+) s\)", line).group(1)) for line in said]
    assert seconds == [10, 20, 30, 40, 50, 60, 90, 120]


def test_an_unknown_argument_is_refused_before_anything_is_set_up():
    p = subprocess.run(["bash", str(SETUP), "--browsr"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "unknown argument: --browsr (allowed: --browser)" in p.stderr


def test_chromium_only_for_the_browser_tests():
    text = SETUP.read_text()
    stage = text[text.index("# --- 2b."):text.index("# --- 3.")]
    assert stage.index('if [ "$WANT_BROWSER" = 0 ]; then') < stage.index("apt_chromium")
    assert 'setup.sh" --browser' in (REPO / "scripts" / "test.sh").read_text()
    for main_job in ("run_twin.sh", "run_scenario.sh"):
        assert "--browser" not in (REPO / "scripts" / main_job).read_text()
