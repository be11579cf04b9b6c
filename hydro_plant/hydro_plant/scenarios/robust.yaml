description: >
  The mismatch tack (payload +30 %, friction x3 with the Stribeck peak) designed for a
  declared range: payload 0.5-1.6, inertia 0.6-1.5, friction 0.5-3 x the nominal model.
  The design rule (hydro design --scenario robust --controller nec
  exact_linearization_integral adrc arc exact_linearization) takes M0 = 1.5 x the lightest
  corner's J and the inner loop at 115 rad/s, then per law the outer loop, the observer and
  the load-pressure integral (tuning: below): gain >= 6 dB, phase >= 30 deg, delay >= 2
  periods at every corner of the range (hydro margins), the valve quiet there, the smallest
  worst-corner RMS error. arc keeps its tuning: no candidate holds the margins (its
  linearised loop is unstable at every corner). hydro sweep over the same range.
  NEC keeps eq. 51 as the paper has it (controller: nec_integral_bandwidth 0; the design
  tried its integral's pole at 1 and 6 rad/s too): with the integral the heaviest corner's
  loop loses its stability (docs/laws.md).
params: keel_vo70
duration: 12.0
control_period: 0.001
trajectory: {kind: tack, start_deg: 30, end_deg: -30, start_time: 0.5, move_time: 8.0}
truth: {payload_factor: 1.3, inertia_factor: 1.0, friction_factor: 3.0, stribeck: true, hydro_damping_factor: 1.0}
heel: {mean_deg: 0.0, amplitude_deg: 0.0, period: 8.0}
impacts: []
noise: {enabled: true, seed: 1}
uncertainty: {payload_factor: [0.5, 1.6], inertia_factor: [0.6, 1.5], friction_factor: [0.5, 3.0]}
controller: {pressure_bandwidth: 115.0, nominal_inertia_ratio: 1.5, nec_integral_bandwidth: 0.0}
tuning:
  nec: {controller_bandwidth: 6.0, pressure_integral_bandwidth: 1.0, disturbance_intensity: 1.0e9}
  exact_linearization_integral: {controller_bandwidth: 6.0, pressure_integral_bandwidth: 0.0}
  adrc: {controller_bandwidth: 6.0, pressure_integral_bandwidth: 0.0, adrc_observer_bandwidth: 50.0}
  exact_linearization: {controller_bandwidth: 9.0, pressure_integral_bandwidth: 1.0}
