description: >
  Paper experiment 3 (Fig. 5): while holding, a wave slam presses the keel with
  60 kN m from 0.15 s for 1 s (5 ms rise); NEC's n_hat follows the step and
  compensation starts at once. Then a tack.
params: keel_vo70
duration: 12.0
control_period: 0.001
trajectory: {kind: tack, start_deg: 30, end_deg: -30, start_time: 2.0, move_time: 8.0}
truth: {payload_factor: 1.0, inertia_factor: 1.0, friction_factor: 1.0, stribeck: true, hydro_damping_factor: 1.0}
heel: {mean_deg: 0.0, amplitude_deg: 0.0, period: 8.0}
impacts: [{time: 0.15, torque: 60000.0, duration: 1.0, rise: 0.005}]
noise: {enabled: true, seed: 1}
