"""
Several coupled axes (paper eq. 3, 22-24, 54, 59; Fig. 4-5 for the three-axis crane).

Margins: each bound is 2-5x the figure measured with seed 1 (docs/results.md, "Several coupled
axes"); the order of the controllers and the stability condition are what the tests hold.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydro_controller import closed_loop, laws
from hydro_plant import crane
from hydro_plant.scenario import resolve

pytestmark = pytest.mark.slow     # closed-loop runs of the three-axis arm: about 10 s in all


@pytest.fixture(scope="module")
def mismatch():
    scenario = resolve("multi_axis")
    return scenario, {c: closed_loop.run(scenario, c) for c in laws.laws_for(scenario)}


@pytest.fixture(scope="module")
def known():
    scenario = laws.paper_form(resolve("multi_axis_nominal"))
    return scenario, {c: closed_loop.run(scenario, c) for c in ("nec", "exact_linearization")}


def test_end_point_error_is_eq_59_of_the_joint_errors(mismatch):
    scenario, runs = mismatch
    log = runs["pd"].log
    g = scenario.truth.mechanics.packed()
    for k in (0, 3000, 9999):
        want = np.linalg.norm(crane.end_point(log["angle_ref"][k], g)
                              - crane.end_point(log["angle"][k], g))
        assert np.linalg.norm(log["end_point_ref"][k]
                              - log["end_point"][k]) == pytest.approx(want, rel=1e-12)
    # PD leaves a real error to measure (m)
    assert runs["pd"].metrics["max_position_error_m"] > 0.1


def test_decentralised_nec_beats_exact_linearisation_under_payload_and_friction_mismatch(mismatch):
    """
    Paper experiment 2 for N joints: +50 % payload, 3x friction.

    Measured: NEC 1.6 mm RMS (5.8 mm max) at the end point, exact linearisation 82 mm, PD 430 mm.
    """
    _, runs = mismatch
    nec, el, pd = (runs[c].metrics for c in ("nec", "exact_linearization", "pd"))
    assert nec["rms_position_error_m"] < 0.1 * el["rms_position_error_m"]
    assert nec["max_position_error_m"] < 0.015
    assert el["rms_position_error_m"] < pd["rms_position_error_m"]
    for axis in nec["axes"]:                                        # every joint, not just the sum
        assert nec["axes"][axis]["rms_error_rad"] < 0.2 * el["axes"][axis]["rms_error_rad"]
        assert nec["axes"][axis]["valve_saturation_fraction"] < 0.02


def test_with_known_parameters_exact_linearisation_tracks_and_nec_is_close(known):
    """
    Paper experiment 1 for N joints, NEC in the paper's form (`laws.paper_form`).

    Centralised exact linearisation has M(q) and h exactly (measured 0.74 mm RMS, 1.0 mm max); NEC,
    knowing only M0, leaves more (2.1 mm RMS).
    """
    _, runs = known
    nec, el = runs["nec"].metrics, runs["exact_linearization"].metrics
    assert el["rms_position_error_m"] < 0.002 and el["max_position_error_m"] < 0.003
    assert el["rms_position_error_m"] < nec["rms_position_error_m"] < 0.006


def test_each_axis_observer_tracks_its_lumped_nonlinearity(mismatch):
    """
    n_j holds gravity, friction and the coupling through M(q) and h.

    After the first 0.3 s each observer follows its own within 3 % of its drive's torque capacity
    D_m (p_S - p_T), noise included (measured 0.9 %, 1.4 % and 0.8 % for slew, boom and jib).
    """
    scenario, runs = mismatch
    log = runs["nec"].log
    after = log["time"] > 0.3
    for j, joint in enumerate(scenario.nominal.joints):
        n, n_hat = log["disturbance_true"][after, j], log["disturbance_hat"][after, j]
        assert np.sqrt(np.mean((n_hat - n) ** 2)) < 0.03 * capacity_of(scenario, j), joint.name
    # a real load
    assert np.max(np.abs(log["disturbance_true"][after, 1])) > 0.5 * capacity_of(scenario, 1)


def capacity_of(scenario, j: int) -> float:
    d = scenario.nominal.joints[j].drive
    return d.displacement * (d.supply_pressure - d.tank_pressure)


def test_decentralised_nec_needs_the_coupling_condition():
    """
    The shipped move keeps eig(M0 M(q)^-1) below 2 (measured 1.40).

    With the jib opened out to -80..-40 deg the coupling is stronger (measured 4.2): decentralised
    NEC with the inner loop as before issue 16 (no demand filter) falls into a limit cycle on the
    valves (measured 51 % of the boom's steps saturated, a 21 Hz limit cycle, 158 mm RMS at the
    end point, worse than exact linearisation's 112 mm), as the small-gain condition warns. The
    demand filter (the default, 25 rad/s) takes the limit cycle out, but the valve still
    saturates (measured 16 % of the boom's steps, 0.63 V chatter, 37 mm RMS). That is NEC as
    the paper has it (eq. 51); hydro's default, with integral action on the position error,
    tracks closer (13 mm) but is no safer past the condition: the boom's valve saturated in
    31 % of its steps, a 14.5 Hz limit cycle.
    """
    scenario = resolve("multi_axis")
    assert laws.decentralisation_margin(scenario) < 2.0
    trajectory = dict(scenario.trajectory,
                      jib={**scenario.trajectory["jib"], "start_deg": -80, "end_deg": -40})
    default = dataclasses.replace(scenario, trajectory=trajectory)
    assert laws.decentralisation_margin(default) > 2.0
    strong = dataclasses.replace(default, controller={**default.controller,
                                                      "nec_integral_bandwidth": 0.0})
    unfiltered = dataclasses.replace(strong, controller={**strong.controller,
                                                         "torque_filter_bandwidth": 0.0})
    nec = closed_loop.run(unfiltered, "nec").metrics
    assert nec["rms_position_error_m"] > 0.05
    assert nec["axes"]["boom"]["valve_saturation_fraction"] > 0.2
    assert nec["axes"]["boom"]["limit_cycle_amplitude_rad"] is not None
    filtered = closed_loop.run(strong, "nec").metrics["axes"]["boom"]
    assert filtered["limit_cycle_amplitude_rad"] is None
    assert filtered["valve_saturation_fraction"] > 0.05
    integral = closed_loop.run(default, "nec").metrics["axes"]["boom"]
    assert integral["valve_saturation_fraction"] > 0.2
    assert integral["limit_cycle_amplitude_rad"] is not None
