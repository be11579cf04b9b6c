"""
The sea and the heel sensor (docs/sea.md): physics invariants with the keel's real numbers.

Lift of fin and bulb: x4 with twice the speed, proportional to leeway, to windward on either
tack, damping the keel's own motion; the JONSWAP record's Hs and peak period; the waves'
decay with depth; the roll's J phi_ddot; the IMU heel's bias and noise; the scenario rules.
"""
import dataclasses
import math

import numpy as np
import pytest
from scipy.signal import welch

from hydro_plant import dynamics as dyn
from hydro_plant import parameters as P
from hydro_plant import scenario as S
from hydro_plant.plant import HydrostaticPlant, keel_plant
from hydro_plant.sea import KNOT, jonswap, pack, wave_elevation

KEEL = P.load("keel_vo70")


def sea_section(speed_kn=20.0, leeway_deg=3.0, hs=0.0, tp=8.0, direction_deg=135.0,
                roll_deg=0.0, roll_period=6.0, components=128, seed=1):
    """Return a validated sea: section in SI, as `scenario._sea` gives it."""
    return {"boat_speed": speed_kn * KNOT, "leeway": math.radians(leeway_deg),
            "leeway_heel": math.radians(2.0),
            "waves": {"significant_height": hs, "peak_period": tp,
                      "direction": math.radians(direction_deg), "peak_enhancement": 3.3,
                      "components": components, "seed": seed},
            "roll": {"amplitude": math.radians(roll_deg), "period": roll_period}}


def steady_heel(deg):
    """Return the plant's heel array of a constant sailing heel [deg] and no roll."""
    return dyn.environment(math.radians(deg), 0.0, 8.0)[0]


def lift(speed_kn, leeway_deg, heel_deg=10.0, q_deg=30.0, w=0.0):
    sea = pack(sea_section(speed_kn, leeway_deg), KEEL)
    return dyn.sea_torque(math.radians(q_deg), w, 0.0, KEEL.inertia, steady_heel(heel_deg), sea)


def test_lift_torque_grows_with_speed_squared_and_with_leeway():
    base = lift(10.0, 3.0)
    assert lift(20.0, 3.0) == pytest.approx(4.0 * base, rel=1e-12)
    assert lift(10.0, 6.0) == pytest.approx(2.0 * base, rel=1e-12)
    assert lift(10.0, 1.5) == pytest.approx(0.5 * base, rel=1e-12)
    assert lift(0.0, 3.0) == 0.0 and lift(20.0, 0.0) == 0.0
    # the size: 20 kn, 3 deg, the keel 20 deg from the vertical: a fin of 2.5 m^2 with lift
    # slope 4.3/rad at 2 m and the bulb make tens of kN m, 10-50 % of the drive's 250 kN m
    drive = KEEL.displacement * KEEL.supply_pressure
    assert 0.1 * drive < lift(20.0, 3.0) < 0.5 * drive


def test_lift_acts_to_windward_on_either_tack_and_fades_with_the_fin_s_cant_from_vertical():
    # heel > 0: windward is the q > 0 side, the lift pushes the keel that way (torque > 0)
    assert lift(20.0, 3.0, heel_deg=10.0, q_deg=30.0) > 0.0
    # the other tack, mirrored: the same torque to the other side
    assert lift(20.0, 3.0, heel_deg=-10.0, q_deg=-30.0) == pytest.approx(
        -lift(20.0, 3.0, heel_deg=10.0, q_deg=30.0), rel=1e-12)
    # angle of attack leeway * cos(q - heel): the keel 60 deg from the vertical gets half of
    # what it gets upright (the depth does not matter without waves)
    upright = lift(20.0, 3.0, heel_deg=10.0, q_deg=10.0)
    assert lift(20.0, 3.0, heel_deg=10.0, q_deg=70.0) == pytest.approx(0.5 * upright, rel=1e-12)


def test_lift_damps_the_keel_s_own_motion_in_proportion_to_speed():
    still, moving = lift(20.0, 3.0), lift(20.0, 3.0, w=0.1)
    assert moving < still
    slow = lift(10.0, 3.0, w=0.1) - lift(10.0, 3.0)
    # the fin's speed at its arm changes the angle of attack by r w / U: linear in U
    assert moving - still == pytest.approx(2.0 * slow, rel=1e-12)
    # rho U (A_f a_f r_f^2 + A_b a_b r_b^2) / 2 per rad/s, from the parameter file by hand:
    # 0.5 * 1025 * 10.289 * (2.5 * 4.3 * 2.0^2 + 1.5 * 0.5 * 4.2^2) = 2.965e5 N m s/rad
    assert (still - moving) / 0.1 == pytest.approx(2.965e5, rel=2e-3)


def test_the_jonswap_spectrum_holds_the_energy_of_its_significant_height():
    # DNV-RP-C205's normalisation A_g = 1 - 0.287 ln(gamma) is good to a few per cent
    omega = np.linspace(0.05, 20.0, 400001)
    for gamma in (1.0, 3.3, 5.0):
        m0 = np.trapezoid(jonswap(omega, 3.0, 8.0, gamma), omega)
        assert 4.0 * math.sqrt(m0) == pytest.approx(3.0, rel=0.03), gamma
    s = jonswap(omega, 3.0, 8.0, 3.3)
    assert omega[np.argmax(s)] == pytest.approx(2 * math.pi / 8.0, rel=1e-3)


def test_the_realised_wave_record_has_the_asked_significant_height_and_peak_period():
    sea = pack(sea_section(speed_kn=0.0, hs=3.0, tp=8.0, seed=7), KEEL)
    dt = 0.25                                    # s; 3 h of record
    t = np.arange(int(3 * 3600 / dt)) * dt
    eta = np.array([wave_elevation(ti, sea, False) for ti in t])
    assert 4.0 * eta.std() == pytest.approx(3.0, rel=0.03)
    f, psd = welch(eta, fs=1.0 / dt, nperseg=4096)
    assert 1.0 / f[np.argmax(psd)] == pytest.approx(8.0, rel=0.08)
    # at 20 kn the boat meets the same waves faster (head seas): same Hs, shorter periods
    moving = pack(sea_section(speed_kn=20.0, hs=3.0, tp=8.0, seed=7, direction_deg=180.0), KEEL)
    met = np.array([wave_elevation(ti, moving) for ti in t])
    assert 4.0 * met.std() == pytest.approx(3.0, rel=0.03)
    fm, psdm = welch(met, fs=1.0 / dt, nperseg=4096)
    wp = 2 * math.pi / 8.0
    encounter = wp + wp * wp / 9.81 * 20.0 * KNOT      # w_e = w + k U in head seas [rad/s]
    assert 2 * math.pi * fm[np.argmax(psdm)] == pytest.approx(encounter, rel=0.1)


def test_the_waves_reach_the_bulb_weaker_than_the_fin_by_exp_minus_k_dz():
    sea = pack(sea_section(hs=3.0, components=16), KEEL)
    one = np.ascontiguousarray(sea[:2])          # the header and one component
    k = one[1, dyn.WAVE_NUMBER]
    assert k == pytest.approx(one[1, dyn.WAVE_FREQUENCY] ** 2 / 9.81)
    for t in (0.3, 1.7):
        v_fin, v_bulb, _ = dyn.wave_kinematics(t, 2.0, 4.5, one)
        assert v_bulb / v_fin == pytest.approx(math.exp(-k * 2.5), rel=1e-12)


def test_the_hull_s_roll_turns_the_keel_with_j_times_the_roll_acceleration():
    sea = pack(sea_section(speed_kn=0.0, leeway_deg=0.0, roll_deg=4.0, roll_period=6.0), KEEL)
    heel = dyn.environment(0.0, math.radians(2.0), 20.0, roll_amplitude=math.radians(4.0),
                           roll_period=6.0)[0]
    h = 1e-4
    for t in (0.4, 1.1, 2.9, 4.6):
        phi_ddot = (dyn.heel_angle(t + h, heel) - 2 * dyn.heel_angle(t, heel)
                    + dyn.heel_angle(t - h, heel)) / h ** 2
        torque = dyn.sea_torque(0.3, 0.0, t, KEEL.inertia, heel, sea)
        # q is measured from the hull; the keel hangs at q = phi, so J q_ddot gains J phi_ddot
        assert torque == pytest.approx(KEEL.inertia * phi_ddot, rel=1e-5)
    # 4 deg every 6 s: J (2 pi / 6)^2 0.07 rad = 8 kN m at the roll's extremes
    assert abs(KEEL.inertia * (2 * math.pi / 6.0) ** 2 * math.radians(4.0)) == pytest.approx(
        8.0e3, rel=0.02)


def test_a_free_keel_keeps_its_motion_in_the_earth_while_the_hull_rolls_under_it():
    # next to no gravity moment, friction, damping or motor torque: J q_ddot = J phi_ddot, so
    # the keel's angle from the vertical, q - phi, keeps the rate it started with, -phi_dot(0)
    free = KEEL.with_changes(keel_mass=1.0, coulomb_friction_positive=0.0,
                             coulomb_friction_negative=0.0, static_friction=0.0,
                             viscous_friction=0.0, hydro_damping=0.0, displacement=1e-8)
    roll = (math.radians(4.0), 6.0)
    sea = pack(sea_section(speed_kn=0.0, leeway_deg=0.0, roll_deg=4.0), free)
    plant = keel_plant(free, heel=(0.0, 0.0, 8.0), roll=roll, sea=sea, sensor_noise=False)
    phi_dot0 = roll[0] * 2 * math.pi / roll[1]
    for _ in range(1500):
        plant.step([0.0])
    assert plant.heel_angle() == pytest.approx(roll[0], rel=1e-6)          # at its extreme
    assert plant.angles[0] - plant.heel_angle() == pytest.approx(-phi_dot0 * 1.5, rel=1e-2)
    # without the sea's roll coupling the same keel would stay put relative to the hull
    still = keel_plant(free, heel=(0.0, 0.0, 8.0), roll=roll, sensor_noise=False)
    for _ in range(1500):
        still.step([0.0])
    assert abs(still.angles[0]) < 1e-3


@pytest.mark.parametrize("bias_deg", [0.0, 0.5])
def test_the_imu_heel_is_the_truth_plus_bias_plus_the_stated_noise(bias_deg):
    sc = S.resolve("nominal")
    sc = dataclasses.replace(sc, heel_sensor=(math.radians(0.1), math.radians(bias_deg)),
                             heel=(math.radians(12.0), math.radians(3.0), 8.0, 0.0))
    n = 40000
    plant = HydrostaticPlant.for_scenario(sc)
    measured = plant.measured_heel_series(n)
    truth = np.array([dyn.heel_angle(k * sc.control_period, plant.heel) for k in range(n)])
    error = measured - truth
    sigma = math.radians(0.1)
    assert abs(error.mean() - math.radians(bias_deg)) < 4 * sigma / math.sqrt(n)
    assert error.std() == pytest.approx(sigma, rel=4 / math.sqrt(2 * n))
    # one draw per step: reading a step twice, or not at all, does not move the stream
    plant = HydrostaticPlant.for_scenario(sc)
    for k in range(6):
        if k in (1, 4):
            assert plant.measured_heel() == plant.measured_heel() == measured[k]
        plant.step([0.0])
    assert plant.measured_heel() == measured[6]
    # noise: {enabled: false} takes the noise away, the bias stays
    quiet = HydrostaticPlant.for_scenario(dataclasses.replace(sc, noise=False))
    assert quiet.measured_heel() == pytest.approx(quiet.heel_angle() + math.radians(bias_deg),
                                                  abs=1e-15)


def test_offshore_loads_with_its_sea_in_si_and_a_scenario_without_sea_has_none():
    sc = S.resolve("offshore")
    assert sc.sea["boat_speed"] == pytest.approx(10.289, rel=1e-4)            # 20 kn in m/s
    assert sc.sea["waves"]["significant_height"] == 3.0
    assert abs(sc.truth.drives[0].keel_mass / sc.nominal.drives[0].keel_mass - 1.0) <= 0.03 + 1e-12
    plant = HydrostaticPlant.for_scenario(sc)
    assert plant.sea.shape == (1 + 128, dyn.SEA_COLUMNS)
    assert plant.heel[4] == pytest.approx(math.radians(4.0))                   # the roll
    # the sailing heel changes sign at the tack's middle (4.5 s): the lift follows it
    assert dyn.sailing_heel(4.0, plant.heel) > 0.0 > dyn.sailing_heel(5.0, plant.heel)
    assert HydrostaticPlant.for_scenario(S.resolve("mismatch")).sea.shape[0] == 0


def test_sea_is_refused_where_it_does_not_apply(tmp_path):
    import yaml

    crane = yaml.safe_load((S.SCENARIO_DIR / "multi_axis.yaml").read_text())
    crane["sea"] = {"boat_speed_kn": 10.0}
    with pytest.raises(S.ScenarioError, match="'sea' applies to the keel only"):
        S.parse(crane)
    doc = yaml.safe_load((S.SCENARIO_DIR / "offshore.yaml").read_text())
    doc["params"] = "bench_rig"
    with pytest.raises(S.ScenarioError, match="'sea' needs the keel's hydrodynamics"):
        S.parse(doc)
    for change, message in [
            (lambda d: d["sea"]["waves"].update(significant_height_m=20.0),
             "'sea.waves.significant_height_m' = 20 is out of range"),
            (lambda d: d["sea"].update(current_kn=2.0), "unknown key(s) sea.current_kn"),
            (lambda d: d["sea"]["roll"].update(phase=1.0), "unknown key(s) sea.roll.phase"),
            (lambda d: d["heel_sensor"].update(noise_deg=-1.0),
             "'heel_sensor.noise_deg' = -1 is out of range")]:
        bad = yaml.safe_load((S.SCENARIO_DIR / "offshore.yaml").read_text())
        change(bad)
        with pytest.raises(S.ScenarioError) as err:
            S.parse(bad)
        assert message in str(err.value)
