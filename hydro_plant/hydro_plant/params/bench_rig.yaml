name: bench_rig
description: >
  A laboratory test rig: a 50 kg pendulum arm on a small hydraulic rotary actuator fed by
  a 100 bar power unit through a 10 L/min servo valve. SI units; pressures are gauge.
parameters:
  keel_mass: {value: 50.0, unit: kg, source: "steel arm with end mass"}
  cg_distance: {value: 0.5, unit: m, source: "arm geometry"}
  bulb_arm: {value: 0.6, unit: m, source: "end mass centre"}
  inertia: {value: 15.0, unit: kg*m^2, source: "50 kg at 0.5 m (12.5) plus arm and actuator rotor"}
  gravity: {value: 9.81, unit: m/s^2, source: "standard gravity"}
  cant_limit: {value: 0.7853982, unit: rad, source: "+/-45 deg stops of the rig"}
  end_stop_stiffness: {value: 1.0e6, unit: N*m/rad, source: "rubber-padded steel stop"}
  end_stop_damping: {value: 1.5e3, unit: N*m*s/rad, source: "about 0.2 critical contact damping"}
  coulomb_friction_positive: {value: 8.0, unit: N*m, source: "vane actuator seal friction, catalogue breakaway ~2 % of rated torque"}
  coulomb_friction_negative: {value: 7.0, unit: N*m, source: "slight asymmetry of seals"}
  static_friction: {value: 11.0, unit: N*m, source: "Armstrong (1988): breakaway ~1.4x Coulomb"}
  stribeck_velocity: {value: 0.02, unit: rad/s, source: "small bearing Stribeck speed"}
  viscous_friction: {value: 2.0, unit: N*m*s/rad, source: "seal viscous drag"}
  friction_smoothing_velocity: {value: 5.0e-4, unit: rad/s, source: "numerical smoothing of sign(omega)"}
  hydro_damping: {value: 0.0, unit: N*m*s^2/rad^2, source: "in air: no hydrodynamic damping"}
  displacement: {value: 2.0e-5, unit: m^3/rad, source: "vane actuator, 20 cm^3/rad: 200 N m at 100 bar"}
  chamber_volume_a: {value: 1.0e-4, unit: m^3, source: "actuator half volume plus 1 m of 10 mm hose"}
  chamber_volume_b: {value: 1.0e-4, unit: m^3, source: "symmetric"}
  oil_bulk_modulus: {value: 1.4e9, unit: Pa, source: "mineral oil with hose compliance"}
  air_fraction: {value: 0.005, unit: "1", source: "0.5 % entrained air"}
  polytropic_index: {value: 1.4, unit: "1", source: "adiabatic"}
  atmospheric_pressure: {value: 101325.0, unit: Pa, source: "standard atmosphere"}
  oil_density: {value: 860.0, unit: kg/m^3, source: "ISO VG 32 at 40 C"}
  internal_leakage: {value: 1.0e-13, unit: m^3/(s*Pa), source: "vane actuator cross-port leakage ~0.06 L/min at 100 bar"}
  external_leakage: {value: 0.0, unit: m^3/(s*Pa), source: "sealed actuator, no case drain"}
  supply_pressure: {value: 1.0e7, unit: Pa, source: "100 bar lab power unit"}
  tank_pressure: {value: 1.0e5, unit: Pa, source: "1 bar return back-pressure"}
  relief_pressure: {value: 1.3e7, unit: Pa, source: "port relief 30 bar over supply"}
  relief_override: {value: 5.0e5, unit: Pa, source: "5 bar override"}
  relief_full_flow: {value: 3.0e-4, unit: m^3/s, source: "18 L/min, more than the valve passes"}
  makeup_conductance: {value: 2.0e-9, unit: m^3/(s*Pa), source: "anti-cavitation check valve: 6 L/min at 0.5 bar below tank"}
  valve_rated_flow: {value: 1.67e-4, unit: m^3/s, source: "10 L/min servo valve"}
  valve_rated_pressure_drop: {value: 7.0e6, unit: Pa, source: "catalogue rating 70 bar total"}
  valve_underlap: {value: 0.003, unit: "1", source: "0.3 % underlap: null leakage ~0.1 L/min"}
  valve_laminar_pressure: {value: 2.0e5, unit: Pa, source: "laminar transition at 2 bar"}
  spool_natural_frequency: {value: 377.0, unit: rad/s, source: "60 Hz servo valve"}
  spool_damping_ratio: {value: 0.7, unit: "1", source: "catalogue"}
  spool_gain: {value: 0.1, unit: 1/V, source: "+/-10 V full travel"}
  input_voltage_limit: {value: 10.0, unit: V, source: "valve amplifier input range"}
  angle_noise: {value: 1.0e-5, unit: rad, source: "encoder noise"}
  angle_resolution: {value: 4.7937e-5, unit: rad, source: "17-bit encoder"}
  speed_noise: {value: 1.0e-3, unit: rad/s, source: "differentiated encoder"}
  speed_resolution: {value: 1.0e-5, unit: rad/s, source: "quantisation"}
  pressure_noise: {value: 2.0e3, unit: Pa, source: "0.02 bar on a 250 bar transducer"}
  pressure_resolution: {value: 5.0e2, unit: Pa, source: "16-bit ADC"}
  flow_noise: {value: 5.0e-7, unit: m^3/s, source: "gear flow meter"}
  flow_resolution: {value: 1.0e-8, unit: m^3/s, source: "quantisation"}
  spool_noise: {value: 1.0e-3, unit: "1", source: "LVDT"}
  spool_resolution: {value: 1.0e-4, unit: "1", source: "quantisation"}
