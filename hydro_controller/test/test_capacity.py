"""
Near the drive's capacity: the torque cap from valve authority, and the move that needs more.

Measured (a 1.4x bulb canted from -30 to 35 deg in 8 s against 10 +/- 5 deg heel,
`hydro sim --engine compiled`): with the fixed 0.9 D_m (p_S - p_T) cap NEC's RMS error was
42.6 mrad with 12.7 % of the steps saturated; with the valve-authority cap 19.9 mrad, 0.9 %,
at up to 246 bar of the 248 bar span.
"""
import math

import pytest

from hydro_controller import batch
from hydro_controller.capacity import shortfalls
from hydro_controller.torque_loop import TorqueLoop
from hydro_plant import parameters
from hydro_plant.scenario import parse, resolve

KEEL = parameters.load("keel_vo70")
SPAN = KEEL.supply_pressure - KEEL.tank_pressure
HEAVY = {"params": "keel_vo70", "duration": 14.0,
         "trajectory": {"kind": "tack", "start_deg": -30, "end_deg": 35, "start_time": 0.5,
                        "move_time": 8.0},
         "truth": {"payload_factor": 1.4}, "heel": {"mean_deg": -10.0, "amplitude_deg": 5.0}}


def test_the_cap_is_what_full_spool_passes_at_the_motor_s_flow():
    loop = TorqueLoop(KEEL)
    k_full = KEEL.valve_rated_flow / math.sqrt(0.5 * KEEL.valve_rated_pressure_drop)
    for speed in (0.05, 0.15, 0.25):
        cap = loop.torque_cap(1.0, speed)              # driving the motion
        p_load = cap / (loop.torque_margin * KEEL.displacement)
        # at that load pressure the full-open orifice passes exactly the flow the motor needs
        flow = k_full * math.sqrt((SPAN - p_load) / 2.0)
        assert flow == pytest.approx(KEEL.displacement * speed + loop.leak_flow, rel=1e-9)
    caps = [loop.torque_cap(1.0, w) for w in (0.0, 0.1, 0.2, 0.3)]
    assert caps == sorted(caps, reverse=True)            # less torque the faster it drives
    # holding or braking: the whole span (less the margin), more than the old fixed 0.9
    assert loop.torque_cap(1.0, -0.2) == loop.torque_cap(-1.0, 0.2) == loop.torque_limit
    assert 0.95 * KEEL.displacement * SPAN < loop.torque_limit < KEEL.displacement * SPAN


def test_a_move_beyond_the_declared_heavy_corner_is_said_and_the_nominal_is_not():
    heavy = parse(dict(HEAVY, uncertainty={"payload_factor": [0.8, 1.4]}), name="heavy")
    found = shortfalls(heavy)
    assert len(found) == 1 and found[0].factors == {"payload_factor": 1.4}
    assert found[0].needed > found[0].available
    assert "payload_factor 1.4" in found[0].message()
    assert shortfalls(parse(HEAVY, name="heavy")) == []   # the nominal model's keel can
    assert shortfalls(resolve("nominal")) == [] and shortfalls(resolve("multi_axis")) == []


def test_nec_uses_the_capacity_on_a_heavy_bulb():
    heavy = parse(HEAVY, name="heavy")
    got = batch.figures(batch.prepare(heavy, "nec"))
    assert got["max_angle_rad"] > math.radians(34.5)           # reaches the 35 deg target
    assert got["max_pressure_Pa"] > 0.95 * SPAN                 # beyond the old 0.9 cap
    assert got["valve_saturation_fraction"] < 0.02              # measured 0.9 %
