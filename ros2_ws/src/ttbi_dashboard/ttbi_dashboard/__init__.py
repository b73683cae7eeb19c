"""Live monitoring dashboard of the TTBI twin's bridge accelerometers (docs/dashboard.md).

Modules: dashboard_node (the command line), node (the rclpy node), aggregator (the run's state
and the frames, ROS-free), series (min/max buckets and samples over the whole run), analysis
(EN 1990 verdict, spectra, exceedance log, CSV), scenario_info (what the page shows of
``--scenario``), web (tornado HTTP + WebSocket server), foxglove_bridge (the topics over the
Foxglove WebSocket protocol), benchmark (latency from publication to the browser), screenshot
(the page on a replayed bag), launch (``dashboard_command`` for launchers). The fields of the serialized messages
are read with ttbi_io.cdr; known data for tests and benchmarks come from ttbi_io.synthetic deck.
"""

from .launch import DEFAULT_PORT, dashboard_command

__all__ = ["DEFAULT_PORT", "dashboard_command"]
