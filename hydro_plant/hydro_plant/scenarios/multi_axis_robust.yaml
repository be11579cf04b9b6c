description: >
  The crane move of multi_axis (payload +50 %, friction x3 with the Stribeck peak)
  designed for a declared range: payload 0.6-1.6 and friction 0.5-3 x the nominal model.
  The design rule (hydro design --scenario multi_axis_robust) takes M0_j = the lightest
  corner's mean diagonal inertias and the inner loops at 100 rad/s: gain >= 6 dB, phase
  >= 30 deg, delay >= 2 periods at every corner (hydro margins).
params: crane_knuckle_boom
duration: 10.0
control_period: 0.001
trajectory:
  slew: {kind: quintic, start_deg: 0, end_deg: 45, start_time: 0.5, move_time: 8.0}
  boom: {kind: quintic, start_deg: 20, end_deg: 45, start_time: 0.5, move_time: 8.0}
  jib: {kind: quintic, start_deg: -130, end_deg: -90, start_time: 0.5, move_time: 8.0}
truth: {payload_factor: 1.5, friction_factor: 3.0, stribeck: true}
noise: {enabled: true, seed: 1}
observer: {design: lqe, observer_bandwidth: 25.0, disturbance_intensity: 1.0e9, measure_speed: true}
uncertainty: {payload_factor: [0.6, 1.6], friction_factor: [0.5, 3.0]}
controller: {controller_bandwidth: 6.0, pressure_bandwidth: 100.0, nominal_inertia_ratio: 1.0,
             reference: generator}
