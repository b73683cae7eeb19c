"""Record, replay and analyse MCAP bags (rosbag2 layout) of the TTBI twin's topics.

- ttbi_record.recorder  - recorder node (serialized subscriptions -> chunked MCAP)
- ttbi_record.player    - replays any ROS 2 MCAP bag with its timing, /clock, rate, loop
- ttbi_record.analyse   - per-sensor peak, RMS, EN 1990 A2 filtered peak, Welch peaks; plots; CSV
- ttbi_record.repair    - rewrites what is readable of a bag cut short as a finalised bag
- ttbi_record.synthetic - the synthetic source's twin and flood modes (ttbi_io.synthetic)

The bag reader and writer, the CDR codecs and the topic names are the message layer's (ttbi_io).
- ttbi_record.benchmark - recorder throughput
"""
