"""
hydro_ros: the ROS plumbing every node of the suite shares, and nothing of the physics.

`roster` (the suite's nodes and topics), `ros_interface` (QoS, messages, parameters,
diagnostics), `raw_messages` (the loop's messages decoded from their serialized bytes),
`lockstep` (stepping and stamp matching), `publisher_guard` (stray publishers), `node_runner`
(how every executable runs) and `suite_node` (the base every suite node mixes in). It imports
rclpy and hydro_common only.
"""
