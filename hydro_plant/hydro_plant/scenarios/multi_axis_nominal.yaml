description: >
  Several coupled axes with known parameters (paper experiment 1 for N joints): the
  crane's move of multi_axis, but the truth is the nominal model. Exact linearisation,
  which has M(q) and h exactly, tracks with (almost) no error; decentralised NEC shows the
  error its observers leave while the coupling changes.
params: crane_knuckle_boom
duration: 10.0
control_period: 0.001
trajectory:
  slew: {kind: quintic, start_deg: 0, end_deg: 45, start_time: 0.5, move_time: 8.0}
  boom: {kind: quintic, start_deg: 20, end_deg: 45, start_time: 0.5, move_time: 8.0}
  jib: {kind: quintic, start_deg: -130, end_deg: -90, start_time: 0.5, move_time: 8.0}
truth: {payload_factor: 1.0, friction_factor: 1.0, stribeck: true}
noise: {enabled: true, seed: 1}
observer: {design: lqe, observer_bandwidth: 25.0, disturbance_intensity: 1.0e9, measure_speed: true}
controller: {controller_bandwidth: 6.0, pressure_bandwidth: 150.0, reference: generator}
