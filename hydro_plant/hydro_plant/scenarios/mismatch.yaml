description: >
  Paper experiment 2 (Fig. 4): the keel carries more payload than the nominal model
  (bulb +30 %) and three times its friction with the Stribeck peak (Armstrong 1988).
  Exact linearisation works from the nominal model; NEC estimates what differs.
params: keel_vo70
duration: 12.0
control_period: 0.001
trajectory: {kind: tack, start_deg: 30, end_deg: -30, start_time: 0.5, move_time: 8.0}
truth: {payload_factor: 1.3, inertia_factor: 1.0, friction_factor: 3.0, stribeck: true, hydro_damping_factor: 1.0}
heel: {mean_deg: 0.0, amplitude_deg: 0.0, period: 8.0}
impacts: []
noise: {enabled: true, seed: 1}
