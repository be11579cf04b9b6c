"""
The bilinear observer.

Error dynamics linear and independent of u (paper §3.4), normal-form check.
"""
import numpy as np
import pytest
from scipy.linalg import expm

from hydro_observer.bilinear_observer import BilinearObserver, BilinearObserverConfig
from hydro_observer.protocol import ObserverState
from hydro_plant import bilinear, parameters
from hydro_plant.identification.excitation import valve_doublets
from hydro_plant.plant import keel_plant

KEEL = parameters.load("keel_vo70")


def make(design="lqe", measure_speed=True, model=None):
    return BilinearObserver(model or bilinear.analytic(KEEL), BilinearObserverConfig(
        inertia=KEEL.inertia, displacement=KEEL.displacement, design=design,
        measure_speed=measure_speed))


# 20 000 RK4 steps of plant and observer: 1-4 s per case
@pytest.mark.slow
@pytest.mark.parametrize("design, measure_speed", [("lqe", True), ("bandwidth", False)])
def test_estimation_error_follows_linear_dynamics_whatever_the_input(design, measure_speed):
    obs = make(design, measure_speed)
    rng = np.random.default_rng(4)
    model = obs.model
    d_true = 3.0e4                                     # constant disturbance torque [N*m]
    x = np.array([0.1, 0.02, 4.0e6])
    x_hat = np.array([0.0, 0.0, 3.0e6, 0.0])
    eps0 = np.append(x, d_true) - x_hat
    F = obs.A - obs.L @ obs.C

    def plant(x, u):
        dx = model.derivative(x, u)
        dx[1] -= d_true / KEEL.inertia
        return dx

    h, T = 1e-5, 0.2
    worst = 0.0
    u = 0.0
    # the error's prediction e^{F t} eps0, step by step: e^{F (k+1) h} = e^{F h} e^{F k h}
    step, predicted = expm(F * h), eps0
    for k in range(int(T / h)):
        if k % 500 == 0:                               # a new random valve voltage every 5 ms
            u = rng.uniform(-8.0, 8.0)

        def joint(z):
            xs, xh = z[:3], z[3:]
            y = xs[obs.C[:, :3].any(axis=0)]           # the measured states
            return np.concatenate([plant(xs, u), obs.continuous_derivative(xh, y, u)])

        z = np.concatenate([x, x_hat])
        k1 = joint(z)
        k2 = joint(z + 0.5 * h * k1)
        k3 = joint(z + 0.5 * h * k2)
        k4 = joint(z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x, x_hat = z[:3], z[3:]
        predicted = step @ predicted
        actual = np.append(x, d_true) - x_hat
        scale = np.array([1e-3, 1e-2, 1e5, 1e3])
        worst = max(worst, float(np.abs((actual - predicted) / scale).max()))
    # integration accuracy, in units of 1 mrad, 0.01 rad/s, 1 bar, 1 kN m
    assert worst < 1e-5


def test_a_model_whose_bilinear_term_needs_an_unmeasured_state_is_refused():
    m = bilinear.analytic(KEEL)
    bad = bilinear.BilinearModel(A=m.A, N=m.N.copy(), b=m.b, C=m.C)
    # flow would depend on omega, not measured here
    bad.N[2, 1] = -1.0e5
    with pytest.raises(ValueError, match="N x is not a function of the measured outputs"):
        make(measure_speed=False, model=bad)


def test_discrete_observer_tracks_the_truth_plant_and_its_disturbance():
    obs = make()
    plant = keel_plant(KEEL, initial_angle=0.2, seed=2)
    u = valve_doublets(4.0, 1e-3, seed=3, amplitude=(0.5, 1.5))
    prev, errors = 0.0, []
    for k, uk in enumerate(u):
        m = plant.measure()[0]
        est = obs.step(m.angle, m.speed, m.load_pressure, prev)
        if k * 1e-3 > 1.0:
            errors.append((est.angle - plant.state[0],
                           est.disturbance - plant.disturbance_torques([KEEL.inertia])[0]))
        plant.step(uk)
        prev = uk
    e = np.array(errors)
    assert np.sqrt(np.mean(e[:, 0] ** 2)) < 1e-4                  # 0.1 mrad
    gravity = KEEL.gravity_moment * np.sin(0.2)
    assert np.sqrt(np.mean(e[:, 1] ** 2)) < 0.05 * gravity          # n_hat within 5 % of the load


def test_state_can_be_saved_and_restored():
    a, b = make(), make()
    for obs in (a, b):
        obs.step(0.1, 0.0, 5.0e6, 0.0)
        obs.step(0.1, 0.01, 5.1e6, 1.0)
    b.set_state(a.get_state())
    for step in range(5):
        ea, eb = a.step(0.1, 0.01 * step, 5.0e6, 1.0), b.step(0.1, 0.01 * step, 5.0e6, 1.0)
        assert ea == eb
    with pytest.raises(ValueError):
        held = a.get_state().held
        a.set_state(ObserverState("bilinear", np.array([1.0, np.nan, 0.0, 0.0]), held))
