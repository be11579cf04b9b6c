name: crane_knuckle_boom
description: >
  A deck-mounted knuckle-boom crane of the 10-15 t*m class (9 m outreach fully extended,
  1 t at the jib tip): slew, main boom and jib, each turned by its own valve-controlled
  hydrostatic rotary drive fed from one 250 bar supply. Scale: main boom 6 m / 2 t, jib
  3 m / 0.6 t, 1 t payload; holding the payload with the main boom level and the jib
  straight out takes about 190 kN*m at the main boom and 38 kN*m at the knuckle. SI units;
  pressures gauge.
geometry:
  slew_inertia: {value: 2000.0, unit: kg*m^2, source: "slew column and king (about 1.5 t within 1.2 m of the axis)"}
  boom_mass: {value: 2000.0, unit: kg, source: "steel box boom 6 m, ~330 kg/m with its end fittings and knuckle"}
  boom_length: {value: 6.0, unit: m, source: "main boom foot to knuckle pin"}
  jib_mass: {value: 600.0, unit: kg, source: "lighter box jib 3 m, ~200 kg/m with the hook block"}
  jib_length: {value: 3.0, unit: m, source: "knuckle pin to tip"}
  payload_mass: {value: 1000.0, unit: kg, source: "rated load at full outreach of a 10-15 t*m crane (9 m x 1 t x g = 88 kN*m plus booms)"}
  pivot_height: {value: 2.0, unit: m, source: "boom foot height above the deck"}
  gravity: {value: 9.81, unit: m/s^2, source: "standard gravity"}
joints:
  slew:
    drive: keel_vo70
    zero_deg: 0.0
    changes:
      cant_limit: {value: 1.0471976, unit: rad, source: "+/-60 deg slew range of the stops (over the side of the deck)"}
      displacement: {value: 0.008, unit: m^3/rad, source: "slew motor with pinion and ring gear reduced to the column: 180 kN*m at 250 bar"}
      chamber_volume_a: {value: 0.014, unit: m^3, source: "half the swept volume plus lines; ~1.9 Hz slew hydraulic mode at 90 t*m^2"}
      chamber_volume_b: {value: 0.014, unit: m^3, source: "symmetric"}
      hydro_damping: {value: 0.0, unit: N*m*s^2/rad^2, source: "in air"}
      coulomb_friction_positive: {value: 1500.0, unit: N*m, source: "slew bearing and gear friction, ~1 % of the drive's torque"}
      coulomb_friction_negative: {value: 1500.0, unit: N*m, source: "symmetric"}
      static_friction: {value: 2200.0, unit: N*m, source: "Armstrong (1988): breakaway ~1.4x Coulomb"}
      viscous_friction: {value: 3000.0, unit: N*m*s/rad, source: "gear and motor viscous drag"}
  boom:
    drive: keel_vo70
    zero_deg: 30.0
    changes:
      cant_limit: {value: 0.7853982, unit: rad, source: "main boom from -15 to 75 deg elevation"}
      displacement: {value: 0.012, unit: m^3/rad, source: "luffing drive: 270 kN*m at 250 bar against 190 kN*m at full outreach (230 kN*m with 1.5 t)"}
      chamber_volume_a: {value: 0.016, unit: m^3, source: "half the swept volume plus lines; ~2.5 Hz hydraulic mode"}
      chamber_volume_b: {value: 0.016, unit: m^3, source: "symmetric"}
      hydro_damping: {value: 0.0, unit: N*m*s^2/rad^2, source: "in air"}
  jib:
    drive: keel_vo70
    zero_deg: -90.0
    changes:
      cant_limit: {value: 1.0471976, unit: rad, source: "jib from -150 (folded) to -30 deg relative to the main boom"}
      displacement: {value: 0.005, unit: m^3/rad, source: "knuckle drive: 110 kN*m at 250 bar against 38 kN*m (57 kN*m with 1.5 t) jib straight out"}
      chamber_volume_a: {value: 0.010, unit: m^3, source: "half the swept volume plus lines; ~3 Hz hydraulic mode"}
      chamber_volume_b: {value: 0.010, unit: m^3, source: "symmetric"}
      hydro_damping: {value: 0.0, unit: N*m*s^2/rad^2, source: "in air"}
      coulomb_friction_positive: {value: 1000.0, unit: N*m, source: "knuckle pin and actuator seal friction"}
      coulomb_friction_negative: {value: 1000.0, unit: N*m, source: "symmetric"}
      static_friction: {value: 1500.0, unit: N*m, source: "Armstrong (1988): breakaway ~1.4x Coulomb"}
      viscous_friction: {value: 2000.0, unit: N*m*s/rad, source: "seal viscous drag"}
      valve_rated_flow: {value: 1.0e-3, unit: m^3/s, source: "60 L/min servo valve"}
