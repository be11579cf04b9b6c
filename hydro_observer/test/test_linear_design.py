"""Linear design tools: repeated-pole placement, LQE, exact discretisation."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import place_poles

from hydro_observer.linear_design import discretize, lqe, observer_gain, place


def test_place_accepts_repeated_poles_that_scipy_refuses():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0 / 1.05e5], [0.0, 0.0, 0.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    with pytest.raises(ValueError):
        place_poles(A.T, C.T, [-20.0, -20.0, -20.0])
    L = observer_gain(A, C, [-20.0, -20.0, -20.0])
    assert np.allclose(np.poly(A - L @ C), np.poly([-20.0] * 3), rtol=1e-9)


def test_place_handles_badly_scaled_states():
    # the bilinear model's states: rad, rad/s and Pa (1e7)
    A = np.array([[0, 1, 0, 0], [-2.29, -0.038, 9.5e-8, -9.5e-6], [0, -1.7e9, -0.17, 0],
                  [0, 0, 0, 0.0]])
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    L = observer_gain(A, C, [-25.0] * 4)
    assert np.allclose(np.poly(A - L @ C), np.poly([-25.0] * 4), rtol=1e-6)


def test_place_refuses_an_uncontrollable_pair():
    with pytest.raises(ValueError, match="not controllable"):
        place(np.diag([-1.0, -2.0]), np.array([[1.0], [0.0]]), [-3.0, -3.0])


def test_lqe_gain_solves_the_filter_riccati_equation():
    A = np.array([[0.0, 1.0], [-4.0, -0.2]])
    C = np.array([[1.0, 0.0]])
    Q, R = np.diag([0.0, 2.0]), np.array([[0.01]])
    L = lqe(A, C, Q, R, state_scale=np.array([1.0, 10.0]))
    # P from L = P C^T R^-1, then A P + P A^T - P C^T R^-1 C P + Q = 0
    P_first_col = L[:, 0] * R[0, 0]
    from scipy.linalg import solve_continuous_are
    P = solve_continuous_are(A.T, C.T, Q, R)
    assert np.allclose(P[:, 0], P_first_col, rtol=1e-9)
    assert np.all(np.linalg.eigvals(A - L @ C).real < 0)


def test_discretize_is_exact_for_held_inputs():
    F = np.array([[0.0, 1.0], [-30.0, -2.0]])
    G = np.array([[0.0], [1.0]])
    Phi, Gamma = discretize(F, G, 0.01)
    x0, v = np.array([0.3, -1.0]), 2.5
    sol = solve_ivp(lambda t, x: F @ x + G[:, 0] * v, (0, 0.01), x0, rtol=1e-12, atol=1e-14)
    assert np.allclose(Phi @ x0 + Gamma[:, 0] * v, sol.y[:, -1], rtol=1e-10, atol=1e-12)
