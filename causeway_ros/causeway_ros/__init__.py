"""Causeway's ROS 2 layer: thin rclpy shells over ``causeway_core`` (DESIGN.md §4-5)."""
