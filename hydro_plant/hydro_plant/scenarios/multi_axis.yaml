description: >
  Several coupled axes (paper eq. 3, 22-24, 54 and Fig. 4-5): a knuckle-boom crane slews
  45 deg while it raises the main boom from 20 to 45 deg and opens the folded jib
  from -130 to -90 deg, all at once in 8 s, so that the
  joints drive each other through M(q) and the Coriolis and centrifugal torques. The
  payload is 50 % heavier than the controllers' model and every joint has three times
  its nominal friction with the Stribeck peak. Decentralised NEC (one observer per axis,
  M0 the mean diagonal inertias) against centralised exact linearisation with the full
  nominal M(q), h and against independent-joint PD.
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
controller: {controller_bandwidth: 6.0, pressure_bandwidth: 150.0, reference: generator}
