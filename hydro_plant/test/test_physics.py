"""Physics invariants of the truth plant: each can fail if the model is wrong."""
import math

import numpy as np
import pytest

from hydro_plant import dynamics as dyn
from hydro_plant import parameters as P
from hydro_plant.plant import keel_plant

KEEL = P.load("keel_vo70")


def run(plant, volts, seconds):
    out = []
    for _ in range(int(round(seconds / plant.control_period))):
        plant.step(volts(plant.time) if callable(volts) else volts)
        out.append(plant.state.copy())
    return np.array(out)


def test_valve_at_null_holds_the_keel_against_gravity_with_only_leakage_drift():
    angle = math.radians(30)
    plant = keel_plant(KEEL, initial_angle=angle, sensor_noise=False)
    states = run(plant, 0.0, 5.0)
    drift_speed = abs(states[-1, dyn.Q] - angle) / 5.0
    # Bound from the leakage paths alone: cross-port and drain leakage at the holding load
    # pressure, plus the largest net flow the underlapped lands can pass at null.
    p_load = KEEL.gravity_moment * math.sin(angle) / KEEL.displacement
    k_valve = KEEL.valve_rated_flow / math.sqrt(0.5 * KEEL.valve_rated_pressure_drop)
    null_flow = k_valve * KEEL.valve_underlap * math.sqrt(KEEL.supply_pressure
                                                          - KEEL.tank_pressure)
    bound = ((KEEL.internal_leakage + KEEL.external_leakage) * p_load
             + null_flow) / KEEL.displacement
    assert drift_speed < bound
    assert drift_speed < math.radians(0.1)            # under 0.1 deg/s: a held keel
    # gravity is carried by the load pressure; friction (stiction while creeping) takes
    # at most its static level
    torque = KEEL.displacement * (states[-1, dyn.PA] - states[-1, dyn.PB])
    gravity = KEEL.gravity_moment * math.sin(states[-1, dyn.Q])
    assert abs(torque - gravity) <= KEEL.static_friction * 1.01


def test_port_flow_equals_displacement_times_speed_plus_leakage_at_constant_speed():
    # no gravity: a true constant speed
    params = KEEL.with_changes(keel_mass=1.0, cg_distance=0.01)
    plant = keel_plant(params, initial_angle=-0.6, sensor_noise=False)
    states = run(plant, 1.0, 10.0)                                 # the 2 Hz mode rings out
    w = states[-200:, dyn.W]
    assert np.ptp(w) < 1e-3 * abs(w.mean()) and w.mean() > 0.02
    q_a, q_b = plant.port_flows()
    x = plant.state
    c = plant.constants[0]
    leak_a = c.c_int * (x[dyn.PA] - x[dyn.PB]) + c.c_ext * x[dyn.PA]
    leak_b = c.c_int * (x[dyn.PA] - x[dyn.PB]) - c.c_ext * x[dyn.PB]
    assert q_a == pytest.approx(c.disp * x[dyn.W] + leak_a, rel=2e-3)
    assert q_b == pytest.approx(c.disp * x[dyn.W] + leak_b, rel=2e-3)


def test_pressures_stay_between_tank_and_relief_under_abuse():
    # slams larger than the drive
    impacts = [(0.5, 3.0e5, 0.1, 0.005), (2.5, -3.0e5, 0.1, 0.005)]
    plant = keel_plant(KEEL, impacts=impacts, sensor_noise=False)
    bang_bang = lambda t: 10.0 if (t % 8.0) < 4.0 else -10.0          # noqa: E731
    states = run(plant, bang_bang, 12.0)
    pressures = states[:, [dyn.PA, dyn.PB]]
    # relief: cracking pressure plus its override at full flow; tank side: the make-up
    # check valve's depression when it passes the largest flow the valve can draw
    c = plant.constants[0]
    q_max = c.k_valve * (1.0 + c.underlap) * math.sqrt(KEEL.supply_pressure)
    assert pressures.max() <= KEEL.relief_pressure + KEEL.relief_override
    assert pressures.min() >= KEEL.tank_pressure - q_max / KEEL.makeup_conductance
    assert pressures.min() + KEEL.atmospheric_pressure > 0.0        # never below vacuum
    assert pressures.max() > KEEL.relief_pressure              # the relief really was exercised
    assert np.abs(states[:, dyn.Q]).max() > KEEL.cant_limit    # and the end stops


def test_end_stop_halts_the_keel_at_the_cant_limit_within_the_stated_penetration():
    plant = keel_plant(KEEL, initial_angle=0.3, sensor_noise=False)
    states = run(plant, 10.0, 4.0)
    c = plant.constants[0]
    approach = states[states[:, dyn.Q] < KEEL.cant_limit, dyn.W].max()
    # penetration bound: kinetic energy absorbed by the contact spring, plus the static
    # deflection under the largest hydraulic torque (relief pressure over tank)
    max_torque = KEEL.displacement * (KEEL.relief_pressure + KEEL.relief_override
                                      - KEEL.tank_pressure)
    bound = approach * math.sqrt(c.inertia / c.stop_k) + max_torque / c.stop_k
    penetration = states[:, dyn.Q].max() - KEEL.cant_limit
    assert 0.0 < penetration < bound < math.radians(0.5)
    assert abs(states[-1, dyn.W]) < 1e-4                       # halted
    assert states[-1, dyn.Q] == pytest.approx(KEEL.cant_limit, abs=bound)


def test_linearised_hydraulic_natural_frequency_matches_the_textbook_formula():
    # At rest the smoothed friction is stiction (slope T_s / omega_eps), which locks the
    # mode; the natural frequency belongs to the oil spring and the inertia, so it is
    # measured with friction removed (gravity, leakage and the valve's null flow stay).
    frictionless = KEEL.with_changes(coulomb_friction_positive=0.0, coulomb_friction_negative=0.0,
                                     static_friction=0.0, viscous_friction=0.0)
    plant = keel_plant(frictionless, initial_angle=0.0, sensor_noise=False)
    x0, c = plant.state, plant.constants[0]
    f0 = np.empty(6)
    dyn.rhs(x0, 0.0, 0.0, c, plant.heel, plant.impacts, plant.sea, f0)
    jac = np.empty((6, 6))
    for j in range(6):
        h = 1e-7 * max(1.0, abs(x0[j]))
        xp = x0.copy()
        xp[j] += h
        fp = np.empty(6)
        dyn.rhs(xp, 0.0, 0.0, c, plant.heel, plant.impacts, plant.sea, fp)
        jac[:, j] = (fp - f0) / h
    # mechanics and chambers (spool decoupled at null)
    modes = np.linalg.eigvals(jac[:4, :4])
    oscillatory = modes[np.abs(modes.imag) > 1.0]
    measured = np.abs(oscillatory[0])
    beta = 0.5 * (dyn.bulk_modulus(x0[dyn.PA], c) + dyn.bulk_modulus(x0[dyn.PB], c))
    formula = math.sqrt(beta * KEEL.displacement ** 2
                        * (1 / KEEL.volume_a(0) + 1 / KEEL.volume_b(0)) / KEEL.inertia)
    assert measured == pytest.approx(formula, rel=0.05)
    assert 1.5 < formula / (2 * math.pi) < 2.5            # DESIGN §1: about 2 Hz


def test_hydraulic_power_in_equals_mechanical_power_plus_losses():
    impacts = [(0.8, 1.0e5, 0.1, 0.01)]
    plant = keel_plant(KEEL, control_period=1e-4, initial_angle=0.2, impacts=impacts,
                       sensor_noise=False)
    c = plant.constants[0]
    volts = lambda t: 0.0 if t < 0.1 else (4.0 if t < 1.2 else -6.0)   # noqa: E731
    e_mech0 = dyn.mechanical_energy(plant.state, c, 0.0)
    samples = []
    for _ in range(int(round(2.0 / plant.control_period))):
        samples.append(dyn.power_terms(plant.state, volts(plant.time), plant.time, c, plant.heel,
                                       plant.impacts))
        plant.step(volts(plant.time))
    samples.append(dyn.power_terms(plant.state, volts(plant.time), plant.time, c, plant.heel,
                                   plant.impacts))
    energy = {k: np.trapezoid([s[k] for s in samples], dx=plant.control_period)
              for k in samples[0]}
    delta_mech = dyn.mechanical_energy(plant.state, c, 0.0) - e_mech0
    hydraulic_in = energy["port"] + energy["makeup"]
    spent = (energy["leakage"] + energy["relief"] + energy["compression"] + energy["friction"]
             + energy["hydro_damping"] + energy["end_stop"] - energy["external"] + delta_mech)
    scale = np.trapezoid([abs(s["port"]) for s in samples], dx=plant.control_period)
    # a real work cycle: > 10 kJ through the ports
    assert scale > 1e4
    assert abs(hydraulic_in - spent) < 1e-3 * scale


def test_sensor_noise_is_seeded_and_can_be_switched_off():
    def readings(noise, seed):
        plant = keel_plant(KEEL, initial_angle=0.1, sensor_noise=noise, seed=seed)
        plant.step(1.0)
        return plant.measure()[0].as_array(), plant.state.copy()

    a, truth = readings(True, 7)
    b, _ = readings(True, 7)
    d, _ = readings(True, 8)
    exact, _ = readings(False, 7)
    assert np.array_equal(a, b) and not np.array_equal(a, d)
    assert exact[0] == truth[dyn.Q] and exact[2] == truth[dyn.PA]
    # quantisation: the angle reading is a whole number of encoder steps
    steps = a[0] / KEEL.angle_resolution
    assert steps == pytest.approx(round(steps), abs=1e-6)
