"""The ROS 2 digital twin of the TTBI simulator (docs/twin.md).

- ttbi_twin.coordinator_node - the coordinator: the STM loop over the two step services, the clock
- ttbi_twin.ros_proxies      - the vehicle and track-bridge nodes as the STM loop's subsystems
- ttbi_twin.twin             - the launcher: the three nodes, the recorder, optionally the dashboard
- ttbi_twin.twin_benchmark   - lockstep latency and the twin's real-time factor

The physics and the STM loop are ttbi_contact's; this package only puts the subsystems behind
ROS 2 services and starts the processes.
"""
