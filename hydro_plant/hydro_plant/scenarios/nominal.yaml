description: >
  Paper experiment 1 (Fig. 3): the parameters are known exactly. Exact linearisation
  tracks with almost no error; NEC shows an error at the start while its observer
  converges from n_hat = 0, then tracks.
params: keel_vo70
duration: 12.0
control_period: 0.001
trajectory: {kind: tack, start_deg: 30, end_deg: -30, start_time: 0.5, move_time: 8.0}
truth: {payload_factor: 1.0, inertia_factor: 1.0, friction_factor: 1.0, stribeck: true, hydro_damping_factor: 1.0}
heel: {mean_deg: 0.0, amplitude_deg: 0.0, period: 8.0}
impacts: []
noise: {enabled: true, seed: 1}
