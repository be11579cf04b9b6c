"""Open-loop valve experiments on the truth plant, for identification and model validation."""
from __future__ import annotations

import numpy as np

from ..parameters import PlantParameters
from ..plant import keel_plant


def valve_doublets(duration: float, dt: float, seed: int,
                   amplitude: tuple[float, float] = (1.0, 4.0),
                   pulse: tuple[float, float] = (0.3, 0.8), rest: float = 0.4) -> np.ndarray:
    """
    Valve voltage [V] per control period: doublets (+a for T, -a for 2T, +a for T, rest).

    Each doublet returns the keel near where it started, so a long sequence of valve
    steps stays inside the cant range in open loop. Amplitudes and pulse lengths are
    drawn uniformly from the given ranges (V, s) with `seed`; signs alternate randomly.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration / dt))
    u = np.zeros(n)
    k = int(round(rest / dt))
    while k < n:
        a = rng.uniform(*amplitude) * rng.choice((-1.0, 1.0))
        m = int(round(rng.uniform(*pulse) / dt))
        for level, length in ((a, m), (-a, 2 * m), (a, m), (0.0, int(round(rest / dt)))):
            u[k:k + length] = level
            k += length
    return u


def run_open_loop(params: PlantParameters, u: np.ndarray, dt: float, sensor_noise: bool = False,
                  seed: int = 0, initial_angle: float = 0.0) -> np.ndarray:
    """Measured [q, omega, p_L] at the start of each control period under input u [V]."""
    plant = keel_plant(params, initial_angle=initial_angle, control_period=dt,
                       sensor_noise=sensor_noise,
                       seed=seed)
    out = np.empty((len(u), 3))
    for k, uk in enumerate(u):
        m = plant.measure()[0]
        out[k] = (m.angle, m.speed, m.load_pressure)
        plant.step(uk)
    return out


def step_experiments(params: PlantParameters, dt: float = 1e-3, step_duration: float = 1.0,
                     amplitudes: tuple[float, ...] = (-2.0, -1.0, -0.5, 0.5, 1.0, 2.0),
                     angles: tuple[float, ...] = (-0.26, 0.0, 0.26)
                     ) -> list[tuple[np.ndarray, np.ndarray]]:
    """
    Valve steps [V] from a hold at each cant angle [rad]: a list of (u, [q, omega, p_L]).

    Each experiment starts at rest, holds 0.1 s at null, then steps the valve for
    `step_duration` seconds. This is the validation set for the bilinear model.
    """
    runs = []
    n_hold, n_step = int(round(0.1 / dt)), int(round(step_duration / dt))
    for angle in angles:
        for a in amplitudes:
            u = np.concatenate([np.zeros(n_hold), np.full(n_step, a)])
            runs.append((u, run_open_loop(params, u, dt, initial_angle=angle)))
    return runs
