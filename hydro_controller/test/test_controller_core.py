"""The controller's step without DDS: every fault a step's inputs can carry, on the step itself."""
import math

import numpy as np
import pytest

from hydro_controller.closed_loop import run
from hydro_controller.controller_core import ControllerCore
from hydro_observer.joint_observers import JointObservers
from hydro_plant.scenario import resolve

NAN, INF = float("nan"), float("inf")
GOOD = dict(angles=(0.5,), speeds=(0.0,), torques=(1.0e5,), reference=[(0.52, 0.0, 0.0)],
            estimate=([0.5], [0.0], [1.0e5]), heel=0.0)


def _core(law="nec"):
    return ControllerCore(law, resolve("mismatch").for_law(law))


def test_a_good_step_is_the_law_s_command():
    core = _core()
    volts = core.step(**GOOD).volts
    assert volts is not None and volts.shape == (1,) and math.isfinite(volts[0])
    assert 0.0 < abs(volts[0]) <= 10.0                      # the valve moves, within its range
    assert (core.counts.commands, core.counts.safe, core.counts.rejected) == (1, 0, 0)


@pytest.mark.parametrize("field, bad", [
    ("angles", (NAN,)), ("speeds", (INF,)), ("torques", (-INF,)), ("heel", NAN),
    ("reference", [(0.52, NAN, 0.0)]), ("estimate", ([0.5], [0.0], [NAN])),
    ("angles", ()), ("torques", (1.0, 2.0)), ("reference", [(0.52, 0.0)]),
    ("estimate", ([0.5], [], [1.0e5]))])
def test_an_input_not_finite_or_short_puts_the_valve_at_null_and_says_so(field, bad):
    core = _core()
    decision = core.step(**{**GOOD, field: bad})
    assert decision.volts is not None and decision.volts.tolist() == [0.0]
    assert decision.rejected and ("not finite or short" in decision.rejected)
    assert (core.counts.rejected, core.counts.safe) == (1, 1)
    # the law's state did not move: the next good step is the first step of a fresh law
    assert core.step(**GOOD).volts.tolist() == _core().step(**GOOD).volts.tolist()


def test_no_estimate_for_a_law_that_needs_one_is_no_command():
    core = _core()
    assert core.step(**{**GOOD, "estimate": None}).volts is None
    assert core.step(**{**GOOD, "reference": None}).volts is None
    assert (core.counts.missing, core.counts.commands) == (2, 0)
    # computed torque needs none
    assert _core("exact_linearization").step(**{**GOOD, "estimate": None}).volts is not None


def test_a_redesign_keeps_the_state_and_a_bad_one_keeps_the_law():
    core = _core("exact_linearization_integral")
    for _ in range(20):
        core.step(**GOOD)
    learnt = core.law.get_state()["integral"].copy()
    assert learnt[0] != 0.0
    core.redesign(controller_bandwidth=4.0)
    assert core.law.get_state()["integral"].tolist() == learnt.tolist()
    law = core.law
    with pytest.raises(ValueError):
        core.redesign(pressure_bandwidth=-1.0)
    assert core.law is law and core.tuning["controller_bandwidth"] == 4.0


def test_the_node_s_steps_over_a_run_are_hydro_sim_s_to_the_bit():
    """The controller and observer steps the nodes run, fed hydro sim's log, give its volts."""
    sc = resolve("mismatch")
    result = run(sc, "nec", duration=0.2)
    log = result.log
    core, observers = ControllerCore("nec", sc.for_law("nec")), JointObservers("nec", sc)
    # the measured q, omega and torque are not logged: replay them through the same plant
    from hydro_plant.plant import HydrostaticPlant
    plant, volts = HydrostaticPlant.for_scenario(sc.for_law("nec")), np.zeros(1)
    for k in range(log["time"].size):
        sensed, heel = plant.sense(), plant.measured_heel()
        q, w, tq = sensed[:, 0].tolist(), sensed[:, 1].tolist(), sensed[:, 7].tolist()
        observers.step(q, w, tq, heel, volts)
        ref = [(log["angle_ref"][k, 0], log["speed_ref"][k, 0], log["accel_ref"][k, 0])]
        volts = core.step(q, w, tq, ref, observers.estimates.T.tolist(), heel).volts
        assert volts[0] == log["valve_volts"][k, 0], k
        plant.step(volts)


def test_observers_coast_over_a_measurement_that_is_not_finite():
    sc = resolve("mismatch")
    obs = JointObservers("nec", sc)
    assert obs.step((NAN,), (0.0,), (1.0e5,), 0.0, [0.0]) is False
    assert obs.finite((0.5,), (0.0,), (1.0e5,), 0.0)
    assert not obs.finite((0.5,), (0.0,), (), 0.0) and not obs.finite((0.5,), (0.0,), (1.0,), NAN)
    twin = JointObservers("nec", sc)
    for o in (obs, twin):
        o.step((0.5,), (0.01,), (1.0e5,), 0.0, [0.0])
    assert obs.step((NAN,), (0.0,), (1.0e5,), 0.0, [0.3]) is False
    twin.coast([0.3])
    # a rejected measurement is one period on the model alone, the same as coasting
    assert np.all(np.isfinite(obs.estimates))
    assert obs.estimates.tolist() == twin.estimates.tolist()
    assert obs.estimates[0, 0] != 0.5                     # it moved (q_dot_hat = 0.01 rad/s)
