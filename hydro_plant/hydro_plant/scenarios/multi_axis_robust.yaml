description: >
  The crane move of multi_axis (payload +50 %, friction x3 with the Stribeck peak)
  designed for a declared range: payload 0.6-1.6 and friction 0.5-3 x the nominal model.
  The design rule (hydro design --scenario multi_axis_robust --controller nec
  exact_linearization_integral adrc arc) takes M0_j = the lightest corner's mean diagonal
  inertias and the inner loops at 100 rad/s, then per law the outer loop, the observer and
  the load-pressure integral (tuning: below): gain >= 6 dB, phase >= 30 deg, delay >= 2
  periods at every corner (hydro margins), the valves quiet there, the smallest
  worst-corner RMS end-point error. arc keeps its tuning: no candidate holds the margins
  (its linearised loop is unstable at every corner). hydro sweep over the same range.
  NEC keeps eq. 51 as the paper has it (controller: nec_integral_bandwidth 0; the design
  tried its integral's pole at 1 and 6 rad/s too): with the integral the heaviest corner's
  loop loses its stability (docs/laws.md).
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
             reference: generator, nec_integral_bandwidth: 0.0}
tuning:
  nec: {controller_bandwidth: 9.0, pressure_integral_bandwidth: 5.0, disturbance_intensity: 1.0e10}
  exact_linearization_integral: {controller_bandwidth: 9.0, pressure_integral_bandwidth: 2.0}
  adrc: {controller_bandwidth: 9.0, pressure_integral_bandwidth: 0.0, adrc_observer_bandwidth: 150.0}
  exact_linearization: {controller_bandwidth: 7.5, pressure_integral_bandwidth: 0.0}
