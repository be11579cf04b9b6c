name: keel_vo70
description: >
  Canting keel of a 70-ft offshore racing yacht (Volvo Ocean 70 class scale) swung by a
  valve-controlled hydraulic rotary drive. SI units throughout; pressures are gauge.
parameters:
  keel_mass: {value: 7000.0, unit: kg, source: "VO70 class: ~7.4 t keel, fin ~2 t + bulb ~5 t (docs/DESIGN.md §1: about 7 t)"}
  cg_distance: {value: 3.5, unit: m, source: "bulb 5 t at 4.2 m, fin 2 t at 1.75 m -> combined CoM 3.5 m below the pivot (docs/DESIGN.md §1)"}
  bulb_arm: {value: 4.2, unit: m, source: "VO70 draft 4.5 m, pivot near the hull bottom: bulb centre ~4.2 m below the pivot"}
  inertia: {value: 1.05e5, unit: kg*m^2, source: "5000*4.2^2 + 2000*3.5^2/3 = 9.6e4 kg m^2, plus ~10 % added water mass of the fin"}
  gravity: {value: 9.81, unit: m/s^2, source: "standard gravity"}
  cant_limit: {value: 0.6981317, unit: rad, source: "+/-40 deg cant, VO70 class rule (docs/DESIGN.md §1)"}
  end_stop_stiffness: {value: 5.0e8, unit: N*m/rad, source: "steel stop with elastomer pad: 0.03 deg penetration at the 280 kN m relief torque"}
  end_stop_damping: {value: 3.0e6, unit: N*m*s/rad, source: "about 0.4 critical damping of the stop contact (2*0.4*sqrt(k*J))"}
  coulomb_friction_positive: {value: 2000.0, unit: N*m, source: "paper eq. 56 / appendix: f2 = 2000 N m"}
  coulomb_friction_negative: {value: 2000.0, unit: N*m, source: "paper eq. 56 / appendix: f3 = 2000 N m"}
  static_friction: {value: 3000.0, unit: N*m, source: "Armstrong (1988): breakaway typically 1.2-1.5x Coulomb for lubricated bearings"}
  stribeck_velocity: {value: 0.01, unit: rad/s, source: "Stribeck speed of large plain bearings, ~5 % of the cant speed"}
  viscous_friction: {value: 4000.0, unit: N*m*s/rad, source: "bearing and motor viscous drag: ~30 % of Coulomb level at 0.15 rad/s"}
  friction_smoothing_velocity: {value: 5.0e-4, unit: rad/s, source: "numerical smoothing of sign(omega); well below encoder-resolvable speeds"}
  hydro_damping: {value: 6.5e4, unit: N*m*s^2/rad^2, source: "fin 2.5 m^2 broadside Cd 1.2 + bulb 1 m^2 Cd 1.0 at 4.2 m in sea water"}
  displacement: {value: 0.01, unit: m^3/rad, source: "docs/DESIGN.md §1: ~0.01 m^3/rad; 250 kN m at 250 bar against 154 kN m gravity at 40 deg"}
  chamber_volume_a: {value: 0.016, unit: m^3, source: "half the swept volume (7 L) plus manifold and hoses; gives the ~2 Hz hydraulic mode"}
  chamber_volume_b: {value: 0.016, unit: m^3, source: "symmetric motor"}
  oil_bulk_modulus: {value: 1.4e9, unit: Pa, source: "mineral oil 1.6 GPa reduced by hose compliance (docs/DESIGN.md §1: 1-1.6 GPa)"}
  air_fraction: {value: 0.005, unit: "1", source: "0.5 % entrained free air at atmospheric pressure, typical of mobile circuits"}
  polytropic_index: {value: 1.4, unit: "1", source: "adiabatic air compression at hydraulic-mode frequencies"}
  atmospheric_pressure: {value: 101325.0, unit: Pa, source: "standard atmosphere"}
  oil_density: {value: 860.0, unit: kg/m^3, source: "ISO VG 32 mineral oil at 40 C"}
  internal_leakage: {value: 2.0e-13, unit: m^3/(s*Pa), source: "vane motor cross-port leakage ~0.2 L/min at 150 bar"}
  external_leakage: {value: 5.0e-14, unit: m^3/(s*Pa), source: "case drain leakage ~0.05 L/min at 150 bar"}
  supply_pressure: {value: 2.5e7, unit: Pa, source: "250 bar supply (docs/DESIGN.md §1: 200-280 bar)"}
  tank_pressure: {value: 2.0e5, unit: Pa, source: "2 bar return line back-pressure"}
  relief_pressure: {value: 2.8e7, unit: Pa, source: "port relief set 30 bar over supply, protects against wave-slam pressure peaks"}
  relief_override: {value: 1.0e6, unit: Pa, source: "10 bar pressure override of a direct-acting relief valve"}
  relief_full_flow: {value: 4.0e-3, unit: m^3/s, source: "240 L/min: passes the full valve flow"}
  makeup_conductance: {value: 2.0e-8, unit: m^3/(s*Pa), source: "anti-cavitation check valve: 60 L/min at 0.5 bar below tank"}
  valve_rated_flow: {value: 2.0e-3, unit: m^3/s, source: "120 L/min proportional servo valve: 80 deg full cant in ~10 s under load"}
  valve_rated_pressure_drop: {value: 7.0e6, unit: Pa, source: "catalogue rating 70 bar total (35 bar per land)"}
  valve_underlap: {value: 0.005, unit: "1", source: "0.5 % land underlap: the null leakage of a servo-quality valve"}
  valve_laminar_pressure: {value: 1.0e5, unit: Pa, source: "orifice flow regularised below 1 bar (turbulent-laminar transition)"}
  spool_natural_frequency: {value: 188.5, unit: rad/s, source: "30 Hz valve bandwidth (docs/DESIGN.md §1: 20-60 Hz)"}
  spool_damping_ratio: {value: 0.7, unit: "1", source: "typical servo valve frequency response (-90 deg at 30 Hz)"}
  spool_gain: {value: 0.1, unit: 1/V, source: "+/-10 V for full spool travel"}
  input_voltage_limit: {value: 10.0, unit: V, source: "+/-10 V valve amplifier input (docs/DESIGN.md §1)"}
  angle_noise: {value: 2.0e-5, unit: rad, source: "absolute encoder noise"}
  angle_resolution: {value: 4.7937e-5, unit: rad, source: "17-bit absolute encoder: 2 pi / 2^17"}
  speed_noise: {value: 5.0e-4, unit: rad/s, source: "tachometer / differentiated encoder noise"}
  speed_resolution: {value: 1.0e-5, unit: rad/s, source: "speed signal quantisation"}
  pressure_noise: {value: 5.0e3, unit: Pa, source: "0.05 bar, 0.1 % class transducer on 400 bar range with electrical noise"}
  pressure_resolution: {value: 1.0e3, unit: Pa, source: "0.01 bar: 16-bit ADC on a 400 bar transducer"}
  flow_noise: {value: 5.0e-6, unit: m^3/s, source: "0.3 L/min turbine flow meter noise"}
  flow_resolution: {value: 1.0e-7, unit: m^3/s, source: "flow signal quantisation"}
  spool_noise: {value: 1.0e-3, unit: "1", source: "LVDT spool position noise, 0.1 % of travel"}
  spool_resolution: {value: 1.0e-4, unit: "1", source: "spool signal quantisation"}
  # --- the keel in the sea (docs/sea.md): what a scenario's sea: needs
  water_density: {value: 1025.0, unit: kg/m^3, source: "sea water at about 15 C and 35 g/kg salinity (ITTC 2011, fresh water and seawater properties)"}
  pivot_depth: {value: 0.3, unit: m, source: "VO70 draft 4.5 m less the bulb arm 4.2 m: the cant pivot sits about 0.3 m below the waterline, inside the canoe body"}
  fin_area: {value: 2.5, unit: m^2, source: "fin span ~3.6 m x mean chord ~0.7 m (the 2.5 m^2 of hydro_damping's source)"}
  fin_lift_slope: {value: 4.3, unit: 1/rad, source: "Helmbold's low-aspect-ratio wing 2 pi A / (2 + sqrt(A^2 + 4)) with A = 3.6^2 / 2.5 = 5.2 (Larsson & Eliasson, Principles of Yacht Design: lift of keels); no end-plate gain, the canted root has a gap"}
  fin_centre_of_effort: {value: 2.0, unit: m, source: "centre of area of a near-constant-chord fin from 0.2 to 3.9 m below the pivot"}
  bulb_lift_area: {value: 1.5, unit: m^2, source: "bulb planform: length ~4 m x diameter ~0.5 m x 0.75 fullness"}
  bulb_lift_slope: {value: 0.5, unit: 1/rad, source: "estimate: a body of revolution that closes at its tail carries no potential-flow lift (slender-body theory, Newman 1977, Marine Hydrodynamics); its viscous lift is a fraction of a wing's"}
  bulb_volume: {value: 0.45, unit: m^3, source: "about 5 t of lead (11.3 t/m^3) in its fairing"}
  bulb_added_mass_coefficient: {value: 1.0, unit: "1", source: "lateral added mass of a slender body of revolution: per strip that of a circle, its displaced mass (Newman 1977, Marine Hydrodynamics, ch. 4)"}
