"""
A drive at its pressure limits, said out loud (issue 32).

The shares of the steps, the warning and the capacity check that says it before the run.

Measured (the issue's case: a keel held at a constant 12 deg heel through the tack, at 18 kn
with 5 deg of leeway, `hydro sim`, NEC): 90.2 mrad RMS, the load pressure at 90 % of the
248 bar supply-to-tank span or more in 40.2 % of the steps, no chamber at the 280 bar relief
nor at the tank; the capacity check: 232 kN m needed at t = 4.92 s where the valve gives 142.
On `nominal`, `offshore` and `impact` every share is 0 (at most 131 bar of load pressure).
"""
import dataclasses

import numpy as np
import pytest

from hydro_controller import batch, pressure_limits, sweep
from hydro_controller.capacity import shortfalls
from hydro_controller.closed_loop import run
from hydro_plant.plant import HydrostaticPlant
from hydro_plant.scenario import parse, resolve

AT_ITS_LIMIT = {
    "params": "keel_vo70", "duration": 12.0,
    "trajectory": {"kind": "tack", "start_deg": 30, "end_deg": -30, "start_time": 0.5,
                   "move_time": 8.0},
    "heel": {"mean_deg": 12.0, "amplitude_deg": 0.0},
    "sea": {"boat_speed_kn": 18.0, "leeway_deg": 5.0}}


def test_a_slam_on_a_closed_valve_puts_one_chamber_at_relief_and_the_other_at_the_tank():
    """The relief valve and the make-up valve are physics: the shares count exactly them."""
    system = resolve("nominal").truth
    d = system.drives[0]
    plant = HydrostaticPlant(system, impacts=[(0.05, 3e5, 0.3, 0.01)], sensor_noise=False)
    pa, pb = np.empty(500), np.empty(500)
    for k in range(500):
        plant.step([0.0])
        pa[k], pb[k] = plant.state[2], plant.state[3]
    got = pressure_limits.shares(pa, pb, d.supply_pressure, d.relief_pressure, d.tank_pressure)
    # 300 kN m on a 0.01 m^3/rad motor is 300 bar of load pressure: more than the relief holds
    assert got["pressure_at_relief_fraction"] > 0.3                   # measured 0.48
    assert got["pressure_at_tank_floor_fraction"] > 0.3               # measured 0.50
    # the relief holds the chamber within its override (measured 285.5 bar of 280 + 10)
    assert max(pa.max(), pb.max()) < d.relief_pressure + d.relief_override
    # NaN steps (a realtime run over DDS may miss some) are left out, not counted as clear
    pa[::2] = np.nan
    half = pressure_limits.shares(pa, pb, d.supply_pressure, d.relief_pressure,
                                  d.tank_pressure)
    assert half["pressure_at_relief_fraction"] == pytest.approx(
        got["pressure_at_relief_fraction"], abs=0.02)
    nothing = pressure_limits.shares(pa * np.nan, pb, d.supply_pressure, d.relief_pressure,
                                     d.tank_pressure)
    assert set(nothing.values()) == {None}


def test_a_drive_at_its_limit_is_said_before_the_run_and_in_its_figures():
    limit = parse(AT_ITS_LIMIT, name="at_its_limit")
    found = shortfalls(limit)            # the fin's lift at 18 kn and 5 deg, the 12 deg heel
    assert len(found) == 1 and found[0].needed > 1.3 * found[0].available   # 232 vs 142 kN m
    without_sea = parse({k: v for k, v in AT_ITS_LIMIT.items() if k != "sea"}, name="calm")
    assert shortfalls(without_sea) == []      # the lift is what the check did not know
    reference = run(limit, "nec").metrics
    assert reference["load_pressure_at_limit_fraction"] > 0.2            # measured 0.402
    assert reference["pressure_at_relief_fraction"] == 0.0               # at supply, not relief
    lines = pressure_limits.warnings({"nec": reference})
    assert len(lines) == 1 and lines[0].startswith("warning: nec, keel_cant: the drive at its "
                                                   "limit") and "torque ceiling" in lines[0]
    # the compiled loop counts the same steps
    compiled = batch.figures(batch.prepare(limit, "nec"))
    for name in pressure_limits.FIGURES:
        assert compiled[name] == pytest.approx(reference[name], rel=1e-9, abs=1e-12), name
    # where the drive has room every share is 0 and nothing is said
    calm = run(dataclasses.replace(resolve("nominal"), duration=6.0), "nec").metrics
    assert all(calm[name] == 0.0 for name in pressure_limits.FIGURES)
    assert pressure_limits.warnings({"nec": calm}) == []


def test_a_sweep_says_in_how_many_samples_the_drive_was_at_its_limit():
    limit = parse(AT_ITS_LIMIT, name="at_its_limit")
    result = sweep.run(limit, [("payload_factor", 0.3, 1.0)], count=3, grid=True,
                       controllers=("nec",))
    summary = result.summary()["nec"]["load_pressure_at_limit_fraction"]
    shares = result.axis_column("nec", "load_pressure_at_limit_fraction")
    assert summary["samples"] == int(np.sum(shares > 0)) and summary["samples"] >= 1
    assert summary["worst"] == pytest.approx(shares.max())
    lines = pressure_limits.sweep_warnings(result.summary(), len(result.factors))
    assert len(lines) == 1 and f"in {summary['samples']} of 3 samples" in lines[0]
