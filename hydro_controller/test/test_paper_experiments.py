"""
The paper's three experiments (§4, Fig. 3-5) on the shipped scenarios, with measured margins.

NEC and its inner loop in the paper's form (`laws.paper_form`: everything in n, n_hat from 0,
a proportional load-pressure loop); hydro's defaults are in test_strong_baselines.py.

Measured on keel_vo70 with noise on (seed 1), 1 ms control, tack 30 -> -30 deg in 8 s:
  nominal:  EL rms 0.15 mrad; NEC max error 0.87 mrad at 0.19 s (observer converging),
            0.48 mrad at most after 1 s
  mismatch: NEC rms 0.32 mrad, EL rms 7.65 mrad: ratio 0.042 (claim: <= 0.2)
  impact:   n_hat reaches 90 % of the 60 kN m step in ~10 ms against a designed 19 ms
"""
import numpy as np
import pytest

from hydro_plant.scenario import resolve
from hydro_controller.closed_loop import run
from hydro_controller.laws import paper_form
from hydro_observer.factory import make_observers

pytestmark = pytest.mark.slow      # six 12 s closed loops


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ("nominal", "mismatch", "impact"):
        scenario = paper_form(resolve(name))
        out[name] = {c: run(scenario, c) for c in ("nec", "exact_linearization")}
    return out


def error(result):
    return np.abs(result.joint_log()["angle_ref"]
                  - result.joint_log()["angle"]), result.joint_log()["time"]


def test_known_parameters_exact_linearization_near_zero_and_nec_error_in_observer_convergence(
        runs):
    el, nec = runs["nominal"]["exact_linearization"], runs["nominal"]["nec"]
    # 0.05 % of the 60 deg tack (measured 0.15 mrad)
    assert el.metrics["rms_error_rad"] < 5e-4
    e, t = error(nec)
    t_peak = t[e.argmax()]
    # s: the observer's start-up, then the tack begins
    convergence = 1.0
    # NEC's worst error is while n_hat converges
    assert t_peak < convergence
    assert e[t > convergence].max() < 0.7 * e.max()        # measured 0.48/0.87 = 0.55
    assert nec.metrics["observer_settle_time_s"] < 0.2


def test_mismatch_nec_rms_error_at_most_a_fifth_of_exact_linearization(runs):
    nec = runs["mismatch"]["nec"].metrics["rms_error_rad"]
    el = runs["mismatch"]["exact_linearization"].metrics["rms_error_rad"]
    assert nec <= 0.2 * el                                  # paper claim; measured 0.042
    assert el > 3e-3                                        # and the mismatch really hurts EL


def test_impact_n_hat_follows_the_step_within_the_designed_time(runs):
    nec = runs["impact"]["nec"]
    log, scenario = nec.joint_log(), paper_form(resolve("impact"))
    t0, torque, duration, rise = scenario.impacts[0]
    t = log["time"]
    before = log["disturbance_true"][(t > t0 - 0.05) & (t < t0)].mean()
    after = log["disturbance_true"][(t > t0 + 0.1) & (t < t0 + 0.3)].mean()
    step = after - before
    # the impact enters n with its sign flipped; the held keel's static friction flips with it
    assert abs(step + torque) <= 2 * scenario.truth.drives[0].static_friction * 1.05
    reached = (log["disturbance_hat"] - before) / step >= 0.9
    t90 = t[(t >= t0) & reached][0] - t0
    designed = make_observers("nec", scenario)[0].disturbance_rise_time()
    # the impact itself rises over `rise`; the inner loop's demand filter (torque_loop) slows
    # the drive's answer that n_hat also sees by about a control period (measured 20 -> 24 ms)
    assert t90 <= designed + rise + 2 * scenario.control_period
    e, _ = error(nec)
    window = (t >= t0) & (t <= t0 + duration + 0.5)
    el_e, _ = error(runs["impact"]["exact_linearization"])
    assert e[window].max() < 2e-3                              # bounded: 2 mrad = 8 mm at the bulb
    assert e[window].max() < 0.2 * el_e[window].max()          # compensation starts at once
