"""Run bags (rosbag2-compatible MCAP): the writer, repair of truncated files, replay over DDS, the
offline re-decode and its divergence report, and a Rerun view. The recorder node is
:mod:`causeway_ros.recorder`; the CLI is :mod:`causeway_ros.bag_cli`.
"""
