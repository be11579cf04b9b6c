"""
Benchmarks (`make bench`, docs/benchmarks.md): what the suite costs, against its floor.

`benchmarks` (every benchmark; `python -m hydro_bringup.bench NAME ...`), `skeleton` (the
suite's nodes doing no work, the floor the DDS loop is compared with; handed to the launcher
as the nodes to run), `publish_cost` and `soak` (the 10-minute realtime soak). Nothing outside
this folder imports it.
"""
