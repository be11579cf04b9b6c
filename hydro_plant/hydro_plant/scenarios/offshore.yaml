description: >
  The keel offshore (issue 15, docs/sea.md): a keel that was weighed (payload +3 %),
  twice its nominal friction with the Stribeck peak, at 20 kn with 3 deg of leeway in
  a 3 m sea (JONSWAP, Tp 8 s, waves from 45 deg off the bow) that rolls the boat 4 deg
  every 6 s, during a tack that takes the sailing heel from +14 to -14 deg; the laws
  read the heel from an IMU (0.1 deg noise). Neither the lift, nor the waves, nor the
  roll is in the controllers' nominal model.
params: keel_vo70
duration: 12.0
control_period: 0.001
trajectory: {kind: tack, start_deg: 30, end_deg: -30, start_time: 0.5, move_time: 8.0}
truth: {payload_factor: 1.03, inertia_factor: 1.0, friction_factor: 2.0, stribeck: true, hydro_damping_factor: 1.0}
# the sailing heel crosses zero at the tack's middle (4.5 s): 15 sin(2 pi t / 24 + 112.5 deg)
heel: {mean_deg: 0.0, amplitude_deg: 15.0, period: 24.0, phase_deg: 112.5}
heel_sensor: {noise_deg: 0.1, bias_deg: 0.0}
sea:
  boat_speed_kn: 20.0
  leeway_deg: 3.0
  waves: {significant_height_m: 3.0, peak_period_s: 8.0, direction_deg: 135.0, seed: 1}
  roll: {amplitude_deg: 4.0, period_s: 6.0}
impacts: []
noise: {enabled: true, seed: 1}
