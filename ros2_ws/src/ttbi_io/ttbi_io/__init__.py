"""The TTBI twin's message layer (docs/recording.md "Library use"): everything that turns the
simulation's numbers into ROS 2 messages and bags and back, in one package.

- ttbi_io.constants       - topic and service names, message types, QoS profiles, EN 1990 deck limits
- ttbi_io.cdr             - CDR encoders and decoders of every message type the twin writes
- ttbi_io.sample_messages - the (topic, CDR bytes) of one sensor sample, as nodes and runner write them
- ttbi_io.msg_definitions - ros2msg schema texts and type hashes from the .msg files
- ttbi_io.bag             - the rosbag2/MCAP bag writer (bag_metadata: its metadata.yaml;
                            mcap_checkpoint: the crash-safe checkpoints)
- ttbi_io.bag_reader      - the bag reader (copes with unfinished and cut-short bags)
- ttbi_io.ros_support     - what every node of the twin shares (imports rclpy)
- ttbi_io.synthetic       - the synthetic source of known messages for tests and benchmarks

Nothing here imports rclpy at import time except ros_support; the physics modules of the other
packages import nothing from here.
"""
