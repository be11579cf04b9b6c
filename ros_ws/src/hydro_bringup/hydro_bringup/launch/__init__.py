"""
Launching: one run of the node suite, from its configuration to its summary.

`run` (SuiteConfig, run_suite: start, watch, summarise), `processes` (the suite's OS processes:
each node or composed group started as `ros2 run` would, stopped cleanly), `container`
(several nodes in one process), `domain_check` (suite nodes already on the domain, foreign
ones mid-run), `faults` and `fault_injector` (what a fault-injection run breaks, and the node
that breaks it). Knows no benchmark: a benchmark hands its own nodes in.
"""
