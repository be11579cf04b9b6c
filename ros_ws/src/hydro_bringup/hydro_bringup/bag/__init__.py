"""
Bags: rosbag2-compatible MCAP recordings, written, read, recovered, replayed.

`definitions` (message definitions a bag carries), `writer` and `reader` (the bag itself,
no ROS on the hot path), `series` (a recorded run as the per-step log `hydro sim` gives),
`recorder` (record topics as `ros2 bag record` does) and `player` (replay as `ros2 bag play`).
"""
