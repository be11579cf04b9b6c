"""
The laws offshore and on the IMU's heel (issue 15; docs/sea.md).

Every law runs the `offshore` scenario (a weighed keel, friction x2, 20 kn, Hs 3 m, roll,
noisy heel) with finite figures and the keel inside its end stops; the loop hands the laws
the measured heel: a 1 deg IMU bias makes exact linearisation's gravity feed-forward wrong
by m g l cos(q - phi) * 1 deg, and the keel sags by that over the law's stiffness J w_c^2.
"""
import dataclasses
import math

import numpy as np
import pytest

from hydro_controller.closed_loop import run
from hydro_controller.laws import laws_for
from hydro_plant.scenario import resolve

OFFSHORE = resolve("offshore")


@pytest.mark.slow                  # seven 12 s closed loops
@pytest.mark.parametrize("law", laws_for(OFFSHORE))
def test_every_law_runs_offshore_with_finite_figures_inside_the_end_stops(law):
    result = run(OFFSHORE, law)
    m = result.metrics
    for name in ("rms_error_rad", "max_error_rad", "rms_position_error_m", "max_pressure_Pa"):
        assert math.isfinite(m[name]) and m[name] > 0.0, name
    limit = OFFSHORE.truth.drives[0].cant_limit
    assert -limit < m["min_angle_rad"] and m["max_angle_rad"] < limit
    # the laws read the IMU: 0.1 deg of noise about the true heel (sampling error 4 %)
    log = result.log
    error = log["heel_measured"] - log["heel"]
    assert np.std(error) == pytest.approx(math.radians(0.1), rel=0.04)
    assert abs(np.mean(error)) < 4 * math.radians(0.1) / math.sqrt(len(error))


def test_exact_linearization_reads_the_measured_heel_and_sags_by_its_bias():
    base = resolve("nominal")
    hold = {"keel_cant": {**base.trajectory["keel_cant"], "start_time": 3.0}}
    quiet = dataclasses.replace(base, noise=False, trajectory=hold, duration=2.5)
    errors = []
    for bias in (0.0, math.radians(1.0)):
        log = run(dataclasses.replace(quiet, heel_sensor=(0.0, bias)),
                  "exact_linearization").joint_log()
        errors.append(log["angle_ref"][-1] - log["angle"][-1])
    p = base.nominal.drives[0]
    q = math.radians(30.0)
    # the law believes the heel 1 deg larger: it holds m g l (sin q - sin(q - 1 deg)) too little
    torque = p.gravity_moment * (math.sin(q) - math.sin(q - math.radians(1.0)))
    sag = torque / (p.inertia * base.controller["controller_bandwidth"] ** 2)
    assert sag == pytest.approx(9.6e-4, rel=0.02)                      # rad, by hand
    assert errors[1] - errors[0] == pytest.approx(sag, rel=0.05)
