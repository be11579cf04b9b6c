# Parameters of the several-axis (arm) nodes, for `--ros-args --params-file arm.yaml`.
# Values shown are the defaults; gains and M0 come from the scenario file.
/**:
  ros__parameters:
    scenario: multi_axis       # a several-axis scenario (arm:) name or path
plant:                         # hydro_plant arm_plant
  ros__parameters:
    duration: 0.0              # s; 0: the scenario's
    command_timeout: 0.05      # s of sim time: valves to null when the newest valid command is older
    command_wait: 1.0          # s wall: step without a command after this
    resend_period: 0.5         # s wall: republish the waiting measurement
    hold: false                # do not step until ~/start is called
arm_observer:                  # hydro_observer arm_observer
  ros__parameters:
    kind: nec                  # nec | bilinear (one per axis)
arm_controller:                # hydro_controller arm_controller
  ros__parameters:
    law: nec                   # nec | exact_linearization | pd
arm_trajectory:                # hydro_controller arm_trajectory
  ros__parameters: {}
