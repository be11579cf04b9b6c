"""
The bilinear model of the drive (paper §3.2, eq. 11; docs/DESIGN.md §2).

``x_dot = A x + (N_s x + b) u``, ``y = C x`` with ``x = [q, omega, p_L]`` (rad, rad/s, Pa)
and ``u`` the valve voltage [V]. The orifice flow is bilinearised about a working load
pressure, ``Q_L ~ (k_q - k_qp sign(u) p_L) u``, so the bilinear matrix switches sign with
the valve opening: ``N_s = sign(u) N`` (a valve is bilinear on each side of null; the
paper's "sgn" in §1). ``N x`` depends on ``p_L`` alone, which is measured, so the
observer normal form condition ``N x = N_y y`` holds for ``C`` that measures p_L.

Two ways to get A, N, b: `analytic` from the physical parameters at an operating point,
`identify` by least squares from recorded input and measurement arrays.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .parameters import PlantParameters

STATE_NAMES = ("angle", "speed", "load_pressure")
STATE_UNITS = ("rad", "rad/s", "Pa")


@dataclass
class BilinearModel:
    """ẋ = A x + (sign(u) N x + b) u (or (N x + b) u when ``sign_switched`` is False), y = C x."""

    A: np.ndarray
    N: np.ndarray
    b: np.ndarray
    C: np.ndarray
    sign_switched: bool = True
    source: str = "analytic"
    notes: dict = field(default_factory=dict)

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def derivative(self, x: np.ndarray, u: float) -> np.ndarray:
        """ẋ of eq. 11 at state x and input u [V]."""
        n = self.N * (np.sign(u) if self.sign_switched else 1.0)
        return self.A @ x + (n @ x + self.b) * u

    def simulate(self, u: np.ndarray, x0: np.ndarray, dt: float, substeps: int = 4) -> np.ndarray:
        """States over a zero-order-hold input sequence, RK4 with `substeps` per sample."""
        x = np.asarray(x0, dtype=float).copy()
        out = np.empty((len(u), self.order))
        h = dt / substeps
        for k, uk in enumerate(u):
            out[k] = x
            for _ in range(substeps):
                k1 = self.derivative(x, uk)
                k2 = self.derivative(x + 0.5 * h * k1, uk)
                k3 = self.derivative(x + 0.5 * h * k2, uk)
                k4 = self.derivative(x + h * k3, uk)
                x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return out

    def output_injection(self, tol: float = 1e-9) -> np.ndarray:
        """N_y with N = N_y C (observer normal form); raises if no such N_y exists."""
        n_y, *_ = np.linalg.lstsq(self.C.T, self.N.T, rcond=None)
        n_y = n_y.T
        residual = np.abs(n_y @ self.C - self.N).max()
        if residual > tol * max(1.0, np.abs(self.N).max()):
            raise ValueError("N x is not a function of the measured outputs (N != N_y C): the "
                             "bilinear term needs states that C does not measure")
        return n_y

    def describe(self) -> str:
        """Return the matrices with their units, for printing."""
        lines = [f"bilinear model ({self.source}), x = [q rad, omega rad/s, p_L Pa], u = valve "
                 "voltage V",
                 "  x_dot = A x + (sign(u) N x + b) u" if self.sign_switched
                 else "  x_dot = A x + (N x + b) u"]
        for name, mat in (("A", self.A), ("N", self.N), ("b", self.b[:, None]), ("C", self.C)):
            lines.append(f"  {name} =")
            for row in np.atleast_2d(mat):
                lines.append("    [" + "  ".join(f"{v: .5e}" for v in row) + "]")
        for key, value in self.notes.items():
            lines.append(f"  {key}: {value}")
        return "\n".join(lines)


def load_pressure_gain(params: PlantParameters, angle: float = 0.0) -> float:
    """k_h = beta(p_mean) (1/V_A + 1/V_B) [Pa/m^3]: p_L stiffness of the two chambers."""
    from .dynamics import bulk_modulus, constants  # local: keeps this module light to import

    c = constants(params)
    p_mean = 0.5 * (params.supply_pressure + params.tank_pressure)
    beta = bulk_modulus(p_mean, c)
    return beta * (1.0 / params.volume_a(angle) + 1.0 / params.volume_b(angle))


def valve_coefficients(params: PlantParameters,
                       working_load_pressure: float) -> tuple[float, float]:
    """
    (k_q [m^3/(s*V)], k_qp [m^3/(s*V*Pa)]): Q_L ~ (k_q - k_qp sign(u) p_L) u.

    From Q_L = K s sqrt((p_S - p_T - sign(s) p_L)/2) linearised in p_L at the working
    load pressure (docs/DESIGN.md §2), with s = k_u u (spool dynamics neglected: 30 Hz
    against the 2 Hz hydraulic mode).
    """
    p = params
    k_valve = p.valve_rated_flow / math.sqrt(0.5 * p.valve_rated_pressure_drop)
    delta = p.supply_pressure - p.tank_pressure
    x0 = working_load_pressure
    root = math.sqrt(0.5 * (delta - x0))
    a = root + x0 / (4.0 * root)
    c = 1.0 / (4.0 * root)
    scale = k_valve * p.spool_gain
    return scale * a, scale * c


def null_flow_pressure_coefficient(params: PlantParameters) -> float:
    """
    K_c0 = -dQ_L/dp_L at valve null [m^3/(s*Pa)]: the damping the underlap gives.

    At null all four lands are open by the underlap; with both chambers near the mean
    pressure each land passes k ul sqrt(dp), so dQ_L/dp_L = k ul / (2 sqrt(dp_mean)).
    """
    p = params
    k_valve = p.valve_rated_flow / math.sqrt(0.5 * p.valve_rated_pressure_drop)
    dp_mean = 0.5 * (p.supply_pressure - p.tank_pressure)
    return k_valve * p.valve_underlap / (2.0 * math.sqrt(dp_mean))


def analytic(params: PlantParameters, working_load_pressure: float | None = None,
             angle: float = 0.0) -> BilinearModel:
    """
    Compute A, N, b, C from the physical parameters at an operating point.

    Gravity is linearised about zero cant (``m g l sin q ~ m g l q``), friction enters as
    its viscous part only, the valve's underlap enters as a flow-pressure coefficient at
    null, the volumes and bulk modulus are taken at `angle` and at the mean supply/tank
    pressure. The default working load pressure is (p_S - p_T)/3,
    the load of a valve at maximum power transfer.
    """
    p = params
    if working_load_pressure is None:
        working_load_pressure = (p.supply_pressure - p.tank_pressure) / 3.0
    k_h = load_pressure_gain(p, angle)
    k_q, k_qp = valve_coefficients(p, working_load_pressure)
    leak = p.internal_leakage + 0.5 * p.external_leakage + null_flow_pressure_coefficient(p)
    J = p.inertia
    A = np.array([[0.0, 1.0, 0.0],
                  [-p.gravity_moment / J, -p.viscous_friction / J, p.displacement / J],
                  [0.0, -k_h * p.displacement, -k_h * leak]])
    N = np.zeros((3, 3))
    N[2, 2] = -k_h * k_qp
    b = np.array([0.0, 0.0, k_h * k_q])
    notes = {"working_load_pressure_Pa": f"{working_load_pressure:.4g}",
             "k_h_Pa_per_m3": f"{k_h:.4g}",
             "k_q_m3_per_s_V": f"{k_q:.4g}", "k_qp_m3_per_s_V_Pa": f"{k_qp:.4g}"}
    return BilinearModel(A=A, N=N, b=b, C=np.eye(3), source="analytic", notes=notes)


def identify(u: np.ndarray, states: np.ndarray, dt: float,
             smoothing_window: float = 0.021) -> BilinearModel:
    """
    Least-squares fit of A, N, b from samples of u [V] and x = [q, omega, p_L].

    The structure is the physical one (q_dot = omega; omega_dot from q, omega, p_L;
    p_L_dot from omega, p_L, u and the bilinear |u| p_L); derivatives come from a
    Savitzky-Golay filter of `smoothing_window` seconds, so noisy recordings work too.
    The input is delayed by nothing: samples are (u_k, x_k) with u_k held over [t_k, t_k+dt).
    """
    u = np.asarray(u, dtype=float)
    x = np.asarray(states, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3 or len(u) != len(x):
        raise ValueError("identify needs u of shape (n,) and states of shape (n, 3)")
    if len(u) < 50:
        raise ValueError(f"identify needs at least 50 samples, got {len(u)}")
    window = max(5, int(round(smoothing_window / dt)) | 1)
    from scipy.signal import savgol_filter      # (1 s to import: only where a fit is made)

    xs = savgol_filter(x, window, 3, axis=0)
    xd = savgol_filter(x, window, 3, deriv=1, delta=dt, axis=0)
    # shift by half a sample: the derivative at t_k + dt/2 is driven by u_k
    mid = 0.5 * (xs[1:] + xs[:-1])
    mid_d = 0.5 * (xd[1:] + xd[:-1])
    uk = u[:-1]
    q, w, pl = mid.T

    def fit(columns: list[np.ndarray], target: np.ndarray) -> np.ndarray:
        M = np.column_stack(columns)
        scale = np.abs(M).max(axis=0)
        scale[scale == 0.0] = 1.0
        theta, *_ = np.linalg.lstsq(M / scale, target, rcond=None)
        return theta / scale

    t_w = fit([q, w, pl], mid_d[:, 1])
    t_p = fit([w, pl, uk, np.abs(uk) * pl], mid_d[:, 2])
    A = np.array([[0.0, 1.0, 0.0], [t_w[0], t_w[1], t_w[2]], [0.0, t_p[0], t_p[1]]])
    N = np.zeros((3, 3))
    N[2, 2] = t_p[3]
    b = np.array([0.0, 0.0, t_p[2]])
    return BilinearModel(A=A, N=N, b=b, C=np.eye(3), source="least-squares identification",
                         notes={"samples": len(u), "derivative_window_s": window * dt})


def nrmse(estimate: np.ndarray, truth: np.ndarray) -> float:
    """
    ||estimate - truth|| / ||truth - mean(truth)||.

    0 is perfect, 1 is no better than the mean.
    """
    truth = np.asarray(truth, dtype=float)
    spread = np.linalg.norm(truth - truth.mean())
    return (float(np.linalg.norm(np.asarray(estimate) - truth) / spread) if spread > 0
            else float("nan"))


def validate(model: BilinearModel, runs: list[tuple[np.ndarray, np.ndarray]],
             dt: float) -> dict[str, float]:
    """
    Compute the NRMSE of q, omega, p_L of `model` over experiments.

    Each experiment is simulated from its measured start.
    """
    sims, truths = [], []
    for u, x in runs:
        sims.append(model.simulate(u, x[0], dt))
        truths.append(x)
    sim, truth = np.concatenate(sims), np.concatenate(truths)
    return {name: nrmse(sim[:, i], truth[:, i]) for i, name in enumerate(STATE_NAMES)}
