description: >
  Long runs (the soak benchmark): the keel swings +/-25 deg with a 12 s period for an
  hour, with the mismatch scenario's payload and friction and a rolling heel, so every
  node works all the time. Realtime at 500 Hz (2 ms), which this machine's Python
  nodes can nearly hold; use it to look for leaks, queue growth and late commands.
params: keel_vo70
duration: 3600.0
control_period: 0.002
trajectory: {kind: sine, offset_deg: 0, amplitude_deg: 25, period: 12.0, start_time: 0.5}
truth: {payload_factor: 1.3, inertia_factor: 1.0, friction_factor: 3.0, stribeck: true, hydro_damping_factor: 1.0}
heel: {mean_deg: 5.0, amplitude_deg: 3.0, period: 8.0}
impacts: []
noise: {enabled: true, seed: 1}
