description: >
  The tack back of identification.yaml: the same mismatched keel tacking from -30 to 30 deg
  (noise seed 2), so that a second recording excites the Coulomb level of the other direction
  (hydro identify BAG BAG).
params: keel_vo70
duration: 12.0
control_period: 0.001
trajectory: {kind: tack, start_deg: -30, end_deg: 30, start_time: 0.5, move_time: 8.0}
truth: {payload_factor: 1.3, inertia_factor: 1.2, friction_factor: 3.0, stribeck: true, hydro_damping_factor: 1.0}
heel: {mean_deg: 0.0, amplitude_deg: 0.0, period: 8.0}
impacts: []
noise: {enabled: true, seed: 2}
