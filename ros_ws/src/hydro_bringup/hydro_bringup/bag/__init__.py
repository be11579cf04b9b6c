"""rosbag2-compatible MCAP bags: message definitions, writer, reader, recovery (no ROS on the hot path)."""
