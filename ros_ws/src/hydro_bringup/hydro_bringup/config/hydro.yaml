# Parameters of every hydro node, for `--ros-args --params-file hydro.yaml`.
# Values shown are the defaults; scenario-derived defaults (gains) come from the scenario file.
/**:
  ros__parameters:
    scenario: nominal          # shipped scenario name or path
    mode: lockstep             # lockstep | realtime
    # every node but the plant also takes trusted_publishers: "" (node names allowed on
    # every input in place of the suite's; "": the suite's)
plant:
  ros__parameters:
    duration: 0.0              # s; 0: the scenario's
    command_timeout: 0.05      # s (realtime): valve to null when the newest command is older
    resend_period: 0.5         # s (lockstep): republish the waiting measurement
    command_source: nec_controller   # commands only while this node is the only publisher
nec_observer:
  ros__parameters:
    autostart: active          # active | inactive | unconfigured
    design: lqe                # lqe | bandwidth
    observer_bandwidth: 25.0   # rad/s (bandwidth design)
    disturbance_intensity: 1.0e+9   # (N m)^2/s (lqe design)
bilinear_observer:
  ros__parameters:
    autostart: inactive
    design: lqe
    observer_bandwidth: 25.0
    disturbance_intensity: 1.0e+9
nec_controller:
  ros__parameters:
    law: nec                   # nec | exact_linearization | exact_linearization_integral | adrc | arc | pd | bls_quadratic
    adrc_observer_bandwidth: 100.0  # rad/s (law adrc)
    controller_bandwidth: 6.0  # rad/s
    pressure_bandwidth: 130.0  # rad/s (the margins: hydro margins)
    pressure_integral_bandwidth: 0.0   # rad/s; 0: a P load-pressure loop
trajectory_node:
  ros__parameters:
    trajectory_yaml: ""        # e.g. "{kind: step, end_deg: 10}"; empty: the scenario's
