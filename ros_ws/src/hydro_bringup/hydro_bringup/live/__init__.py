"""
The live view: a run or a bag shown in Foxglove, and its parameters set from there.

`live_view` (the Foxglove WebSocket server beside a run, and the bag server),
`foxglove_parameters` (Foxglove's parameter requests answered through the nodes' ROS 2
parameter services) and `foxglove_client` (a small client speaking the same protocol).
"""
