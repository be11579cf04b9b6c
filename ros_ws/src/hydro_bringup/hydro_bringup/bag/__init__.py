"""
rosbag2-compatible MCAP bags.

Message definitions, writer, reader, recovery (no ROS on the hot path).
"""
