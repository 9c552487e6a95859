"""Run bags (issue 8): rosbag2-compatible MCAP writer, repair of truncated files, replay over DDS,
and a Rerun view. The recorder node is :mod:`causeway_ros.recorder`; the CLI is :mod:`causeway_ros.bag_cli`.
"""
