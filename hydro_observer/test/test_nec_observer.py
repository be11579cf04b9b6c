"""The NEC extended observer (eq. 38-43) and the trajectory observer (eq. 42)."""
import numpy as np
import pytest

from hydro_observer.nec_observer import NECObserver, NECObserverConfig, TrajectoryObserver

M0 = 1.05e5


def test_bandwidth_design_puts_every_pole_at_minus_omega_o():
    obs = NECObserver(NECObserverConfig(nominal_inertia=M0, design="bandwidth",
                                        observer_bandwidth=30.0,
                                        measure_speed=False))
    assert np.allclose(np.poly(obs.A - obs.L @ obs.C), np.poly([-30.0] * 3), rtol=1e-8)


def test_lqe_design_is_stable_and_faster_with_more_disturbance_intensity():
    slow = NECObserver(NECObserverConfig(nominal_inertia=M0, disturbance_intensity=1e8))
    fast = NECObserver(NECObserverConfig(nominal_inertia=M0, disturbance_intensity=1e10))
    assert np.all(slow.poles.real < 0) and np.all(fast.poles.real < 0)
    assert fast.disturbance_rise_time() < slow.disturbance_rise_time()


@pytest.mark.parametrize("design", ["lqe", "bandwidth"])
def test_n_hat_reaches_90_percent_of_a_step_in_the_designed_time(design):
    obs = NECObserver(NECObserverConfig(nominal_inertia=M0, design=design))
    dt, n_step, tau = 1e-3, 5.0e4, 1.0e5
    q, w = 0.0, 0.0
    obs.step(q, w, tau)
    t90 = None
    for k in range(1, 2000):
        n = n_step if k >= 100 else 0.0                 # the step arrives at 0.1 s
        acc = (tau - n) / M0                            # the exact model M0 q_ddot = tau - n
        q, w = q + w * dt + 0.5 * acc * dt * dt, w + acc * dt
        est = obs.step(q, w, tau)
        if t90 is None and k >= 100 and est.disturbance >= 0.9 * n_step:
            t90 = (k - 100) * dt
    designed = obs.disturbance_rise_time()
    assert t90 is not None and t90 <= designed + 2 * dt


def test_trajectory_observer_recovers_velocity_and_acceleration_of_a_parabola():
    obs = TrajectoryObserver(bandwidth=40.0)
    dt, a = 1e-3, 0.2
    for k in range(3000):
        t = k * dt
        est = obs.update(0.5 * a * t * t)
    assert est[1] == pytest.approx(a * t, rel=1e-3)
    assert est[2] == pytest.approx(a, rel=1e-3)


def test_bad_designs_are_refused():
    with pytest.raises(ValueError, match="observer design must be one of"):
        NECObserverConfig(nominal_inertia=M0, design="magic")
    with pytest.raises(ValueError, match="'observer_bandwidth' must be a positive number"):
        NECObserverConfig(nominal_inertia=M0, observer_bandwidth=-1.0)
