"""
Baselines: exact linearisation is exact on its own model.

The BLS quadratic feedback regulates.
"""
import math

import numpy as np
import pytest

from hydro_controller.baselines import BLSQuadraticFeedback
from hydro_controller.laws import ControlLaw
from hydro_controller.trajectory import make_trajectory
from hydro_plant import bilinear, parameters
from hydro_plant import dynamics as dyn
from hydro_plant.scenario import resolve

KEEL = parameters.load("keel_vo70")


def test_exact_linearization_tracks_perfectly_when_the_model_is_exact():
    # rigid body J q_ddot = u - h(q, q_dot) with the nominal h: eq. 9 makes e_ddot + k_v e_dot +
    # k_p e = 0
    tr = make_trajectory({"kind": "tack", "start_deg": 20, "end_deg": -20, "start_time": 0.2,
                          "move_time": 6.0})
    dt = 1e-4
    law = ControlLaw("exact_linearization", resolve("nominal"), controller_bandwidth=6.0)
    constants = dyn.constants(KEEL)
    q, w = math.radians(20.5), 0.0                     # start 0.5 deg off
    e0 = q - math.radians(20.0)
    errors = []
    for k in range(int(3.0 / dt)):
        r = tr.sample(k * dt)
        u = law.torques(np.array([q]), np.array([w]), None,
                        np.array([[r.angle, r.speed, r.acceleration]]))[0]
        h = (law.mechanics.bias_torques(np.array([q]), np.array([w]))[0]
             + dyn.friction_torque(w, constants))               # the nominal h of the law's model
        acc = (u - h) / KEEL.inertia
        q, w = q + w * dt + 0.5 * acc * dt * dt, w + acc * dt
        errors.append(q - tr.sample((k + 1) * dt).angle)
    # critically damped double pole at -6: e(t) = e0 (1 + 6 t) exp(-6 t)
    t = 3.0
    assert errors[-1] == pytest.approx(e0 * (1 + 6 * t) * math.exp(-6 * t), abs=2e-6)


def test_bls_quadratic_feedback_regulates_the_bilinear_model():
    model = bilinear.analytic(KEEL)
    law = BLSQuadraticFeedback(model, KEEL)
    q_d = math.radians(15.0)
    x = law.set_point(math.radians(20.0))
    dt = 1e-3
    v = []
    for _ in range(int(6.0 / dt)):
        u = law.volts(x[0], x[1], x[2], q_d)
        for _ in range(4):
            x = x + dt / 4 * model.derivative(x, u)
        e = (x - law.set_point(q_d))
        v.append(e @ law.Q @ e)
    assert abs(x[0] - q_d) < 1e-4
    assert v[-1] < 1e-6 * v[0]
    # the Lyapunov matrix is positive definite and certifies the linear part
    assert np.all(np.linalg.eigvalsh(law.Q) > 0)
