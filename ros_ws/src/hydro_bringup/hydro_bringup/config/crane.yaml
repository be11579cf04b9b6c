# The same nodes and parameters as hydro.yaml, for the three-joint crane: only the scenario
# differs (`--ros-args --params-file crane.yaml`). Values shown are the defaults.
/**:
  ros__parameters:
    scenario: multi_axis       # a scenario whose params name an arm (crane_knuckle_boom)
    mode: lockstep             # lockstep | realtime
plant:
  ros__parameters:
    duration: 0.0              # s; 0: the scenario's
    command_timeout: 0.05      # s: valves to null when the newest valid command is older
    resend_period: 0.5         # s (lockstep): republish the waiting measurement
nec_observer:
  ros__parameters:
    autostart: active          # active | inactive | unconfigured (one observer per joint inside)
bilinear_observer:
  ros__parameters:
    autostart: inactive
nec_controller:
  ros__parameters:
    law: nec                   # nec | exact_linearization | pd (bls_quadratic is one joint only)
trajectory_node:
  ros__parameters:
    trajectory_yaml: ""        # one mapping per joint, e.g. "{slew: {kind: step, end_deg: 10}, ...}"
