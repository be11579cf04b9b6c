description: >
  The demo: the mismatch of experiment 2 (payload +30 %, friction x3 with Stribeck)
  and the wave slam of experiment 3 during a tack, with the boat heeling.
params: keel_vo70
duration: 12.0
control_period: 0.001
trajectory: {kind: tack, start_deg: 30, end_deg: -30, start_time: 0.5, move_time: 8.0}
truth: {payload_factor: 1.3, inertia_factor: 1.0, friction_factor: 3.0, stribeck: true, hydro_damping_factor: 1.0}
heel: {mean_deg: 0.0, amplitude_deg: 3.0, period: 6.0}
impacts: [{time: 0.15, torque: 60000.0, duration: 0.3, rise: 0.005}, {time: 5.0, torque: -60000.0, duration: 0.3, rise: 0.005}]
noise: {enabled: true, seed: 1}
