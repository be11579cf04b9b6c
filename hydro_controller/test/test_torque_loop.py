"""Inner loop: the bilinear flow inversion gives the flow asked for; limits hold."""
import pytest

from hydro_controller.torque_loop import TorqueLoop
from hydro_plant import parameters

KEEL = parameters.load("keel_vo70")


@pytest.mark.parametrize("p_l", [-8e6, 0.0, 5e6, 1.2e7])
@pytest.mark.parametrize("speed", [-0.1, 0.0, 0.15])
def test_inversion_delivers_the_desired_load_flow_in_the_bilinear_model(p_l, speed):
    loop = TorqueLoop(KEEL, pressure_bandwidth=100.0)
    demand = KEEL.displacement * (p_l + 5e5)              # 5 bar above the present load pressure
    cmd = loop.command(torque_demand=demand, speed=speed, load_pressure=p_l)
    assert not cmd.saturated
    u = cmd.volts
    flow = (loop.k_q - loop.k_qp * (1 if u >= 0 else -1) * p_l) * u
    wanted = (KEEL.displacement * speed + loop.leak * p_l
              + loop.pressure_bandwidth / loop.k_h * (demand / KEEL.displacement - p_l))
    assert flow == pytest.approx(wanted, rel=1e-9)


def test_torque_and_voltage_limits():
    loop = TorqueLoop(KEEL)
    big = loop.command(torque_demand=1e7, speed=0.0, load_pressure=0.0)
    assert big.saturated and big.torque_demand == pytest.approx(loop.torque_limit)
    assert abs(big.volts) <= KEEL.input_voltage_limit
    fast = loop.command(torque_demand=0.0, speed=5.0, load_pressure=0.0)
    assert fast.saturated and fast.volts == KEEL.input_voltage_limit


def test_the_demand_filter_follows_a_ramp_without_lag_and_cuts_step_to_step_noise():
    import numpy as np

    T, w_f = 1e-3, 25.0
    loop = TorqueLoop(KEEL, demand_filter_bandwidth=w_f, control_period=T)
    ramp = 4e4 * np.arange(2000) * T                       # 40 kN*m/s, as gravity in a tack
    out = np.array([loop.filtered(x) for x in ramp])
    # ramp-invariant: after the transient (~10 / w_f) no lag, where a first-order filter at
    # w_f would lag by 40 kN*m/s / w_f = 1600 N*m
    assert abs(out[-1] - ramp[-1]) < 1.0
    noisy = TorqueLoop(KEEL, demand_filter_bandwidth=w_f, control_period=T)
    white = 1e3 * np.random.default_rng(1).standard_normal(20000)
    through = np.array([noisy.filtered(x) for x in white])
    # rolls off as 2 w_f / s: the step-to-step change of white noise drops by more than 10x
    assert np.std(np.diff(through)) < 0.1 * np.std(np.diff(white))
    off = TorqueLoop(KEEL, demand_filter_bandwidth=0.0)
    assert [off.filtered(x) for x in (1.0, -5.0, 7.0)] == [1.0, -5.0, 7.0]
    with pytest.raises(ValueError, match="torque_filter_bandwidth"):
        TorqueLoop(KEEL, demand_filter_bandwidth=-1.0)


@pytest.mark.parametrize("law", ["nec", "exact_linearization"])
def test_the_inner_loop_brings_the_noise_at_the_valve_down_at_the_same_tracking(law):
    """On `nominal` with noise: <= 0.1 V RMS step to step, RMS error <= 1.2x as before."""
    import dataclasses

    from hydro_controller import batch
    from hydro_plant.scenario import resolve

    sc = resolve("nominal")
    assert sc.noise and sc.controller["torque_filter_bandwidth"] == 25.0      # the default
    # the inner loop before issue 16: no demand filter, the pressure loop at 150 rad/s
    old = dataclasses.replace(sc, controller={**sc.controller, "torque_filter_bandwidth": 0.0,
                                              "pressure_bandwidth": 150.0})
    got, before = (batch.figures(batch.prepare(s, law)) for s in (sc, old))
    # measured: NEC 0.30 -> 0.075 V, 0.263 -> 0.288 mrad; EL 0.31 -> 0.033 V, 0.146 -> 0.164 mrad
    assert before["valve_chatter_V"] > 0.25
    assert got["valve_chatter_V"] <= 0.1
    assert got["rms_error_rad"] <= 1.2 * before["rms_error_rad"]


def test_the_rate_feed_forward_asks_for_the_flow_the_demands_rise_needs():
    """p_L_dot = omega_p (p_des - p_L) + share x p_des_dot: the first-order lag taken out."""
    T, share = 1e-3, 0.5
    plain = TorqueLoop(KEEL, pressure_bandwidth=100.0, control_period=T)
    fed = TorqueLoop(KEEL, pressure_bandwidth=100.0, control_period=T, rate_feedforward=share)
    flows = []
    for loop in (plain, fed):
        for demand in (1e5, 1e5 + 40.0):                   # 40 kN*m/s over one period
            cmd = loop.command(torque_demand=demand, speed=0.0, load_pressure=5e6)
        u = cmd.volts
        flows.append((loop.k_q - loop.k_qp * (1 if u >= 0 else -1) * 5e6) * u)
    rate = 40.0 / T / KEEL.displacement                    # p_L,des_dot [Pa/s]
    assert flows[1] - flows[0] == pytest.approx(share * rate / plain.k_h, rel=1e-9)
