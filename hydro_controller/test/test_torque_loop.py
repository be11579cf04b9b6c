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
