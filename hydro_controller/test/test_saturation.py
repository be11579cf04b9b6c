"""
Torque and valve saturation: a wave slam the drive cannot hold, and what happens after it.

A -150 kN m slam on top of gravity at 30 deg cant asks for ~270 kN m, more than the drive's
0.9 D_m (p_S - p_T) = 223 kN m. Measured (keel_vo70, noise on): NEC saturated 98 % of the
slam, the keel gave way 73 mrad; n_hat stayed within 3.4 kN m of the true n (1.3 %),
because the observer takes the measured, not the demanded, torque: nothing winds up. After
the release the error fell below 1 mrad 1.24 s later, overshooting by 0.11 mrad (0.15 %).
"""
import numpy as np
import pytest

from hydro_controller.closed_loop import run
from hydro_plant.scenario import load

SLAM = -150e3          # N m
START, END = 0.5, 1.0  # s

SCENARIO = f"""
params: keel_vo70
duration: 3.0
control_period: 0.001
trajectory: {{kind: step, start_deg: 30, end_deg: 30, start_time: 0.5}}
truth: {{payload_factor: 1.0, inertia_factor: 1.0, friction_factor: 1.0, stribeck: true,
         hydro_damping_factor: 1.0}}
heel: {{mean_deg: 0.0, amplitude_deg: 0.0, period: 8.0}}
impacts: [{{time: {START}, torque: {SLAM}, duration: {END - START}, rise: 0.005}}]
noise: {{enabled: true, seed: 1}}
"""


@pytest.fixture(scope="module")
def slam(tmp_path_factory):
    path = tmp_path_factory.mktemp("slam") / "slam.yaml"
    path.write_text(SCENARIO)
    scenario = load(path)
    return scenario, run(scenario, "nec").joint_log()


def test_the_slam_saturates_the_drive_and_the_limits_hold(slam):
    scenario, log = slam
    p = scenario.nominal.drives[0]
    # the valve-authority cap (torque_loop.TorqueLoop.torque_cap): at most the stall torque's 0.97
    limit = 0.97 * p.displacement * (p.supply_pressure - p.tank_pressure)
    t = log["time"]
    plateau = (t >= START + 0.05) & (t < END - 0.01)
    assert log["saturated"][plateau].mean() > 0.9
    assert np.nanmax(np.abs(log["torque_demand"])) <= limit * (1 + 1e-12)
    assert np.abs(log["valve_volts"]).max() <= p.input_voltage_limit
    assert max(log["pressure_a"].max(),
               log["pressure_b"].max()) <= scenario.truth.drives[0].relief_pressure


def test_no_windup_the_estimate_follows_the_true_n_while_saturated(slam):
    _, log = slam
    t = log["time"]
    plateau = (t >= START + 0.05) & (t < END - 0.01)
    error = np.abs(log["disturbance_hat"] - log["disturbance_true"])[plateau]
    assert error.max() < 0.05 * abs(SLAM)                  # measured 3.4 kN m = 2.3 % of the slam


def test_after_the_slam_the_keel_returns_without_overshoot(slam):
    _, log = slam
    t = log["time"]
    e = log["angle_ref"] - log["angle"]
    given_way = np.abs(e[(t >= START) & (t < END)]).max()
    assert given_way > 0.02                                # it really was pushed off (73 mrad)
    after = t >= END
    overshoot = (-np.sign(e[t < END][-1]) * e[after]).max()
    assert overshoot < 0.05 * given_way                    # measured 0.15 %
    back = t[after][np.argmax(np.abs(e[after]) < 1e-3)]
    assert np.abs(e[after]).min() < 1e-3 and back - END < 2.0   # measured 1.24 s
