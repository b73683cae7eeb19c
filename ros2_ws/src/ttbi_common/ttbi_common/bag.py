"""Moved to ttbi_io.bag (the message layer, ros2_ws/src/ttbi_io). This re-export stays only until
the last importer of the old name (a test module outside the message layer) names ttbi_io."""

from ttbi_io.bag import *  # noqa: F401,F403
