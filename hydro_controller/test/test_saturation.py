"""
Torque and valve saturation: a wave slam the drive cannot hold, and what happens after it.

A -150 kN m slam on top of gravity at 30 deg cant asks for ~270 kN m, more than the drive's
0.9 D_m (p_S - p_T) = 223 kN m. Measured (keel_vo70, noise on): NEC saturated 96 % of the
slam, the keel gave way 45 mrad; n_hat stayed within 4.5 kN m of the true n (3 % of the slam),
because the observer takes the measured, not the demanded, torque: nothing winds up. After
the release NEC as the paper has it (eq. 51) is back within 1 mrad 1.11 s later, overshooting
by 0.08 mrad (0.2 %); hydro's default NEC, with integral action on its position error, is
back in 0.52 s but overshoots by 6.6 mrad of the 44.7 it gave way (14.7 %), as computed
torque with an integrator does (6.9 of 51.4 mrad, 13.5 %): the error integrated on the way
back, which clamping (no integration into a saturation) does not stop.
"""
import dataclasses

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
    assert error.max() < 0.05 * abs(SLAM)                  # measured 4.5 kN m = 3.0 % of the slam


def recovery(log) -> tuple[float, float, float]:
    """Return how far the keel gave way, its overshoot after the release [rad], the time back."""
    t = log["time"]
    e = log["angle_ref"] - log["angle"]
    given_way = np.abs(e[(t >= START) & (t < END)]).max()
    after = t >= END
    overshoot = (-np.sign(e[t < END][-1]) * e[after]).max()
    assert np.abs(e[after]).min() < 1e-3
    return given_way, overshoot, t[after][np.argmax(np.abs(e[after]) < 1e-3)] - END


def test_after_the_slam_the_keel_returns_as_its_law_promises(slam):
    scenario, log = slam
    given_way, overshoot, back = recovery(log)
    assert given_way > 0.02                                # it really was pushed off (45 mrad)
    paper = dataclasses.replace(scenario, controller={**scenario.controller,
                                                      "nec_integral_bandwidth": 0.0})
    p_given, p_over, p_back = recovery(run(paper, "nec").joint_log())
    assert p_over < 0.05 * p_given and p_back < 2.0        # measured 0.2 %, 1.11 s
    # with the integral: back sooner, and an overshoot of the integral laws' kind
    _, eli_over, _ = recovery(run(scenario, "exact_linearization_integral").joint_log())
    assert back < p_back and overshoot < 0.25 * given_way  # measured 0.52 s, 14.7 %
    assert overshoot < 1.25 * eli_over                     # measured 6.6 against 6.9 mrad
