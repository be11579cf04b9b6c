"""
The crane.

rigid-body mechanics with roll and a load snatch, the plant with three joints, its files.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from hydro_plant import crane, system
from hydro_plant.plant import HydrostaticPlant
from hydro_plant.parameters import ParameterError

ARM = system.load("crane_knuckle_boom")
G = ARM.mechanics.geometry


def _grid(points: int = 5):
    ranges = [np.linspace(j.lower, j.upper, points) for j in ARM.joints]
    return np.array(np.meshgrid(*ranges)).reshape(3, -1).T


def test_mass_matrix_is_symmetric_positive_definite_over_the_joint_ranges():
    for theta in _grid():
        m = crane.mass_matrix(theta, G.packed())
        assert np.allclose(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0.0


def test_gravity_torques_are_the_gradient_of_the_potential_energy():
    """h(q, 0) = dV/dq, by central differences (1e-6 rad) on the closed-form V."""
    for theta in _grid(3):
        h = crane.bias_torques(theta, np.zeros(3), G.packed())
        grad = [(crane.potential_energy(theta + d, G) - crane.potential_energy(theta - d, G))
                / 2e-6
                for d in np.eye(3) * 1e-6]
        assert np.allclose(h, grad, rtol=1e-6, atol=1e-3)


@pytest.mark.parametrize("roll_deg", [7.0, -12.0])
def test_with_the_deck_rolled_gravity_torques_are_still_the_gradient_of_the_potential(roll_deg):
    """
    A roll tilts gravity.

    h(q, 0, roll) = dV(q, roll)/dq, and the slew axis now carries a torque.
    """
    roll = math.radians(roll_deg)
    for theta in _grid(3):
        h = crane.bias_torques(theta, np.zeros(3), G.packed(), roll)
        grad = [(crane.potential_energy(theta + d, G, roll)
                 - crane.potential_energy(theta - d, G, roll)) / 2e-6
                for d in np.eye(3) * 1e-6]
        assert np.allclose(h, grad, rtol=1e-6, atol=1e-3)
    theta = np.array([math.radians(90.0), math.radians(20.0), math.radians(-100.0)])
    # slewed along the roll axis
    assert abs(crane.bias_torques(theta, np.zeros(3), G.packed(), roll)[0]) < 1e-6
    theta[0] = 0.0
    # across it: a real torque
    assert abs(crane.bias_torques(theta, np.zeros(3), G.packed(), roll)[0]) > 1e3


def test_a_vertical_tip_force_acts_through_the_tip_height_gradient():
    """
    The virtual work of a vertical force F at the jib tip.

    Tau = F dz/dq (central differences on z).
    """
    g = G.packed()
    for theta in _grid(3):
        grad = [(crane.end_point(theta + d, g)[2] - crane.end_point(theta - d, g)[2]) / 2e-6
                for d in np.eye(3) * 1e-6]
        assert np.allclose(crane.tip_height_gradient(theta, g), grad, rtol=1e-6, atol=1e-9)


def test_the_unpowered_arm_conserves_energy():
    """
    M(q) q_ddot + h(q, q_dot) = 0 swings boom and jib under gravity while slewing.

    With a wrong Coriolis or centrifugal term T + V drifts. Radau at rtol 1e-11 over 3 s keeps it
    to 1e-7 of the energy exchanged.
    """
    g = G.packed()

    def f(_t, y):
        theta, w = y[:3], y[3:]
        return np.concatenate([w, np.linalg.solve(crane.mass_matrix(theta, g),
                                                  -crane.bias_torques(theta, w, g))])

    y0 = np.array([0.0, math.radians(30), math.radians(-100), 0.6, 0.0, 0.8])
    sol = solve_ivp(f, (0.0, 3.0), y0, method="Radau", rtol=1e-11, atol=1e-12, dense_output=True)
    energy = [crane.kinetic_energy(y[:3], y[3:], G) + crane.potential_energy(y[:3], G)
              for y in sol.sol(np.linspace(0, 3, 301)).T]
    swing = np.ptp([crane.potential_energy(y[:3], G) for y in sol.sol(np.linspace(0, 3, 301)).T])
    assert swing > 1e4                                     # the test moves real energy around (J)
    assert np.ptp(energy) < 1e-7 * swing


def test_end_point_matches_the_geometry():
    x, y, z = crane.end_point(np.array([math.pi / 2, 0.0, 0.0]), G.packed())
    assert (x, y,
            z) == pytest.approx((0.0, G.boom_length + G.jib_length, G.pivot_height), abs=1e-12)
    x, y, z = crane.end_point(np.array([0.0, math.pi / 2, -math.pi / 2]), G.packed())
    assert (x, y,
            z) == pytest.approx((G.jib_length, 0.0, G.pivot_height + G.boom_length), abs=1e-12)


@pytest.mark.slow          # 5 s of a tight implicit solve: make test, not test-fast
def test_coupled_rk4_matches_a_tight_implicit_solver():
    """
    The plant's sub-stepped RK4 against Radau (rtol 1e-9) on the same right-hand side.

    Over 1 s with valve steps on all three joints.
    """
    plant = HydrostaticPlant(ARM, sensor_noise=False,
                             initial_angles=np.radians([0.0, 20.0, -130.0]))
    x0 = plant.state.copy()
    volts = np.array([3.0, 2.0, -2.5])
    for _ in range(1000):
        plant.step(volts)

    def f(t, x):
        return plant.rhs(x, volts, t)

    ref = solve_ivp(f, (0.0, 1.0), x0, method="Radau", rtol=1e-9, atol=1e-9).y[:, -1].reshape(3, 6)
    got = plant.state.reshape(3, 6)
    assert np.ptp(got[:, 0] - x0.reshape(3, 6)[:, 0]) > 0.05          # the joints really moved
    assert np.max(np.abs(got[:, 0] - ref[:, 0])) < 1e-6                 # rad
    assert np.max(np.abs(got[:, 2:4] - ref[:, 2:4])) < 1e-4 * 2.5e7     # Pa


def test_at_null_the_arm_holds_its_load():
    """From the hold state, valves at null: the booms sink by leakage only, under 0.1 deg/s."""
    start = np.radians([10.0, 30.0, -110.0])
    plant = HydrostaticPlant(ARM, sensor_noise=False, initial_angles=start)
    assert np.max(np.abs(plant.accelerations())) < 1e-9
    gravity = crane.bias_torques(start, np.zeros(3), G.packed())
    # the drives carry gravity; what is left is friction at the slow leakage sink speed
    breakaway = np.array([j.drive.static_friction for j in ARM.joints])
    assert np.all(np.abs(plant.motor_torques() - gravity) <= breakaway)
    # the boom holds a real load
    assert plant.motor_torques()[1] > 10 * breakaway.max()
    for _ in range(2000):
        plant.step([0.0, 0.0, 0.0])
    drift = np.degrees(np.abs(plant.angles - start)) / 2.0
    assert drift.max() < 0.1


def test_truth_factors_scale_payload_and_friction():
    truth = ARM.scaled(payload_factor=1.5, friction_factor=3.0)
    assert truth.mechanics.geometry.payload_mass == 1.5 * G.payload_mass
    for a, b in zip(ARM.joints, truth.joints):
        assert b.drive.coulomb_friction_positive == 3.0 * a.drive.coulomb_friction_positive
        assert b.drive.displacement == a.drive.displacement


@pytest.mark.parametrize("change, message", [
    (lambda d: d["geometry"].pop("boom_mass"), "missing ['boom_mass']"),
    (lambda d: d["geometry"]["jib_length"].update(unit="ft"),
     "'geometry.jib_length' has unit 'ft'"),
    (lambda d: d["geometry"]["payload_mass"].update(source=" "), "has no 'source'"),
    (lambda d: d["geometry"]["boom_length"].update(value=-1.0),
     "'geometry.boom_length' = -1 m is out of range [0.1, 50] m"),
    (lambda d: d["joints"]["jib"]["changes"].update(colour={"value": 1, "unit": "1",
                                                            "source": "x"}),
     "unknown drive parameter 'colour'"),
    (lambda d: d["joints"]["boom"]["changes"]["chamber_volume_a"].update(value=0.002),
     "joints.boom: parameter 'chamber_volume_a' is too small"),
    (lambda d: d["joints"].pop("slew"), "joints must be slew, boom, jib"),
])
def test_bad_arm_files_are_refused_naming_the_key(change, message, tmp_path):
    doc = yaml.safe_load((system.ARMS_DIR / "crane_knuckle_boom.yaml").read_text())
    change(doc)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(ParameterError, match=None) as err:
        system.load(path)
    assert message in str(err.value)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["trajectory"].pop("jib"),
     "'trajectory' must be one trajectory mapping with a 'kind' for every joint "
     "(slew, boom, jib)"),
    (lambda d: d["trajectory"]["boom"].update(end_deg=80),
     "trajectory.boom.end_deg = 80 deg is outside the joint's range"),
    (lambda d: d["truth"].update(inertia_factor=2.0),
     "truth.inertia_factor does not apply to the crane"),
    (lambda d: d.update(params=3), "'params' must be a parameter set or arm name or path"),
    (lambda d: d.update(arm=d.pop("params")), "'arm:' is now 'params:'"),
    (lambda d: d.update(impacts=[{"time": 1.0, "torque": 5e3, "duration": 0.2}]),
     "unknown key(s) impacts[0].torque; allowed: time, force, duration, rise (this system's "
     "impacts are a force)"),
    (lambda d: d.update(colour="red"), "unknown key(s) 'colour'"),
])
def test_bad_arm_scenarios_are_refused_naming_the_key(change, message, tmp_path):
    from hydro_plant.scenario import SCENARIO_DIR, ScenarioError, load

    doc = yaml.safe_load((SCENARIO_DIR / "multi_axis.yaml").read_text())
    change(doc)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(ScenarioError) as err:
        load(path)
    assert message in str(err.value)


def test_a_load_snatch_and_the_ship_roll_move_the_crane_as_their_physics_says():
    """
    Held at null.

    A 2 kN downward snatch at the tip for 0.3 s sinks the boom (the knuckle's torque about the boom
    is the force times the horizontal reach); a 5 deg roll across the slew axis makes the slew
    drive carry gravity, which it holds against its friction.
    """
    from hydro_common.safe_yaml import load_yaml
    from hydro_plant.scenario import SCENARIO_DIR, parse

    doc = load_yaml(SCENARIO_DIR / "multi_axis_nominal.yaml", "scenario file")
    doc["noise"] = {"enabled": False, "seed": 1}
    quiet = parse(doc)
    doc["impacts"] = [{"time": 0.1, "force": -2000.0, "duration": 0.3, "rise": 0.01}]
    snatched = parse(doc)
    final = []
    for scenario in (quiet, snatched):
        plant = HydrostaticPlant.for_scenario(scenario)
        for _ in range(400):
            plant.step([0.0, 0.0, 0.0])
        final.append(plant.angles)
    assert final[1][1] < final[0][1] - 1e-4          # the boom gave way downwards (rad)
    doc["impacts"], doc["heel"] = [], {"mean_deg": 5.0, "amplitude_deg": 0.0, "period": 8.0}
    rolled = HydrostaticPlant.for_scenario(parse(doc))
    slew_gravity = crane.bias_torques(rolled.angles, np.zeros(3), G.packed(), math.radians(5.0))[0]
    assert abs(slew_gravity) > 1e3
    # the hold state carries it, less the friction at the slow leakage sink speed
    assert abs(rolled.motor_torques()[0] - slew_gravity) <= ARM.joints[0].drive.static_friction
    level = HydrostaticPlant.for_scenario(quiet)
    # no roll: the slew carries nothing
    assert abs(level.motor_torques()[0]) < 0.1 * abs(slew_gravity)
