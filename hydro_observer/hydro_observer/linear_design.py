"""
Linear design tools the observers and controllers share.

`place` allows repeated poles (scipy's and python-control's `place` refuse them, and
"all poles at -omega_o" is the bandwidth design), `lqr`/`lqe` are the quadratic-optimal
designs, `discretize` is the exact zero-order-hold discretisation used to run a
continuous design at the control period.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_continuous_are


def _scaling(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Diagonal state scaling that balances A (states in rad and Pa differ by 1e7)."""
    from scipy.linalg import matrix_balance

    _, (scale, _perm) = matrix_balance(A, permute=False, separate=True)
    return np.asarray(scale, dtype=float)


def place(A: np.ndarray, B: np.ndarray, poles) -> np.ndarray:
    """
    K with eig(A - B K) = poles; repeated poles allowed.

    Single input: Ackermann's formula in balanced coordinates. Several inputs: the
    first input column that makes (A, b) controllable carries the whole gain (a valid,
    not minimum-norm, solution). Raises ValueError for an uncontrollable pair.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    poles = np.asarray(poles, dtype=complex)
    n = A.shape[0]
    if poles.size != n:
        raise ValueError(f"need {n} poles, got {poles.size}")
    for j in range(B.shape[1]):
        b = B[:, j:j + 1]
        s = _scaling(A, b)
        As, bs = A * (1.0 / s)[:, None] * s[None, :], b / s[:, None]
        ctrb = np.hstack([np.linalg.matrix_power(As, i) @ bs for i in range(n)])
        if np.linalg.matrix_rank(ctrb, tol=1e-10 * np.linalg.norm(ctrb)) < n:
            continue
        coeffs = np.real(np.poly(poles))
        phi = sum(c * np.linalg.matrix_power(As, n - i) for i, c in enumerate(coeffs))
        last = np.zeros((1, n))
        last[0, -1] = 1.0
        ks = last @ np.linalg.solve(ctrb, phi)
        K = np.zeros((B.shape[1], n))
        K[j] = (ks / s[None, :]).ravel()
        if not _same_characteristic_polynomial(A - B @ K, poles):
            raise ValueError("pole placement is numerically ill-conditioned for these poles")
        return K
    raise ValueError("(A, B) is not controllable: no input column reaches every state")


def _same_characteristic_polynomial(M: np.ndarray, poles: np.ndarray) -> bool:
    """Repeated poles split into a small circle numerically, so compare polynomial coefficients."""
    got, want = np.real(np.poly(M)), np.real(np.poly(poles))
    return bool(np.all(np.abs(got - want) <= 1e-6
                       * np.maximum(np.abs(want), 1e-9 * np.abs(want).max())))


def observer_gain(A: np.ndarray, C: np.ndarray, poles) -> np.ndarray:
    """L with eig(A - L C) = poles (dual of `place`)."""
    return place(np.asarray(A).T, np.asarray(C).T, poles).T


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Continuous LQR gain K = R^-1 B^T P."""
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def lqe(A: np.ndarray, C: np.ndarray, process_noise: np.ndarray, measurement_noise: np.ndarray,
        state_scale: np.ndarray | None = None) -> np.ndarray:
    """
    Return the continuous Kalman (LQE) gain L = P C^T R^-1.

    Q is the process noise intensity, R the measurement noise.

    `state_scale` (a typical magnitude per state) conditions the Riccati equation when
    states differ by many decades (rad against Pa); the gain is the same in exact arithmetic.
    """
    s = np.ones(A.shape[0]) if state_scale is None else np.asarray(state_scale, dtype=float)
    r = np.asarray(measurement_noise, dtype=float)
    d = np.sqrt(np.diag(r))                      # outputs normalised by their noise level
    As = A * (1.0 / s)[:, None] * s[None, :]
    Cs = C * s[None, :] / d[:, None]
    Qs = process_noise / np.outer(s, s)
    Rs = r / np.outer(d, d)
    P = solve_continuous_are(As.T, Cs.T, Qs, Rs)
    return s[:, None] * (P @ Cs.T @ np.linalg.inv(Rs)) / d[None, :]


def discretize(F: np.ndarray, G: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation: x_{k+1} = Phi x_k + Gamma v_k for x_dot = F x + G v, v held."""
    n, m = F.shape[0], G.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = F, G
    e = expm(block * period)
    return e[:n, :n], e[:n, n:]


def solve_regulator_equations(A_cl: np.ndarray, B: np.ndarray, W: np.ndarray, E: np.ndarray,
                              F: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    X, K_w with A_cl X - X W - B K_w = -E and F X = G (paper eq. 45-48).

    With x = X w the steady state of x_dot = A_cl x + (E - B K_w) w, w_dot = W w, the
    first condition is invariance of that steady state and the second makes the error
    z = F x + ... vanish on it. For the disturbance (E = N H1, G = 0) this is eq. 45-46;
    the paper prints the right side of eq. 45 as +N H1, a sign that does not reproduce
    its own eq. 49 (K_w1 = -1); the invariance condition does. For the reference
    (E = 0, G = -R H2) it is eq. 47-48.
    """
    n, q = A_cl.shape[0], W.shape[0]
    m, p = B.shape[1], F.shape[0]
    eye_q = np.eye(q)
    top = np.hstack([np.kron(eye_q, A_cl) - np.kron(W.T, np.eye(n)), -np.kron(eye_q, B)])
    bottom = np.hstack([np.kron(eye_q, F), np.zeros((p * q, m * q))])
    lhs = np.vstack([top, bottom])
    rhs = np.concatenate([-E.reshape(-1, order="F"), G.reshape(-1, order="F")])
    sol, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    if np.abs(lhs @ sol - rhs).max() > 1e-8 * max(1.0, np.abs(rhs).max()):
        raise ValueError("the regulator equations have no solution for this model (a transmission "
                         "zero at an eigenvalue of W)")
    X = sol[:n * q].reshape((n, q), order="F")
    K_w = sol[n * q:].reshape((m, q), order="F")
    return X, K_w
