"""Sensor model: what the drive's transducers report, with seeded noise and quantisation."""
from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields
from typing import Any

import numpy as np
from numba import njit

from hydro_common.heel_frame import heel_of_orientation, heel_orientation

from .parameters import PlantParameters

HEEL_NOISE_DEG = 0.1          # deg: the heel IMU's default noise (std), a MEMS IMU's roll
HEEL_NOISE_STD = math.radians(HEEL_NOISE_DEG)   # rad

MEASUREMENT_UNITS = {
    "angle": "rad", "speed": "rad/s", "pressure_a": "Pa", "pressure_b": "Pa",
    "motor_torque": "N*m", "flow_a": "m^3/s", "flow_b": "m^3/s", "spool": "1",
}


@dataclass(frozen=True)
class Measurement:
    """
    One sample of every sensor.

    Pressures gauge; flows positive for positive motion (``flow_a`` into port A, ``flow_b`` out of
    port B); torque ``D_m (p_A - p_B)``.
    """

    angle: float
    speed: float
    pressure_a: float
    pressure_b: float
    motor_torque: float
    flow_a: float
    flow_b: float
    spool: float

    @property
    def load_pressure(self) -> float:
        """p_L = p_A - p_B [Pa]."""
        return self.pressure_a - self.pressure_b

    def as_array(self) -> np.ndarray:
        return np.array(astuple(self))

    @staticmethod
    def field_names() -> tuple[str, ...]:
        return tuple(f.name for f in fields(Measurement))


DRAW_BLOCK = 256     # reads drawn at once by DrawsAhead.one


class DrawsAhead:
    """
    A seeded standard-normal stream, drawn DRAW_BLOCK reads at a time, taken one or many.

    numpy's Generator fills an array one variate after the other, so the draws are the same
    stream as one generator call per read: `one` (the nodes' per-step read) costs a list or
    row index, and `many` (a compiled loop's whole run) takes the draws not yet read first.
    `width` None: one value per read (a float); else a row of `width` per read.
    """

    def __init__(self, rng: np.random.Generator, width: int | None = None) -> None:
        self._rng, self._shape = rng, (() if width is None else (width,))
        self._block: Any = []          # the draws made ahead; from index _next on not read
        self._next = 0

    def one(self) -> Any:
        """Return the next read's draws: a float, or a row (width,)."""
        if self._next >= len(self._block):
            block = self._rng.standard_normal((DRAW_BLOCK, *self._shape))
            self._block = block.tolist() if not self._shape else block
            self._next = 0
        self._next += 1
        return self._block[self._next - 1]

    def many(self, steps: int) -> np.ndarray:
        """Return the draws of the next `steps` reads, (steps, *width)."""
        ahead = np.asarray(self._block[self._next:self._next + steps],
                           dtype=float).reshape(-1, *self._shape)
        self._next += len(ahead)
        if len(ahead) == steps:
            return ahead.copy()
        return np.concatenate([ahead, self._rng.standard_normal((steps - len(ahead),
                                                                 *self._shape))])


class SensorModel:
    """
    Turns true signals into readings: additive Gaussian noise, then quantisation.

    ``enabled=False`` reports the true values exactly (for tests and identification).
    """

    def __init__(self, params: PlantParameters, enabled: bool = True, seed: int = 0) -> None:
        p = params
        self.enabled = enabled
        self._rng = np.random.default_rng(seed)
        self._noise = np.array([p.angle_noise, p.speed_noise, p.pressure_noise, p.pressure_noise,
                                p.flow_noise, p.flow_noise, p.spool_noise])
        self._step = np.array([p.angle_resolution, p.speed_resolution, p.pressure_resolution,
                               p.pressure_resolution, p.flow_resolution, p.flow_resolution,
                               p.spool_resolution])
        self._displacement = p.displacement
        self._draws = DrawsAhead(self._rng, self._noise.size)
        self._zeros = np.zeros(self._noise.size)

    @property
    def noise_std(self) -> np.ndarray:
        """Noise std of [angle, speed, p_A, p_B, Q_A, Q_B, spool] (zeros when disabled)."""
        return self._noise if self.enabled else np.zeros(self._noise.size)

    @property
    def resolution(self) -> np.ndarray:
        """Quantisation step of each reading, in the order of `noise_std` (zeros when disabled)."""
        return self._step if self.enabled else np.zeros(self._step.size)

    def draw_noise(self, steps: int) -> np.ndarray:
        """
        Return the standard-normal draws of the next `steps` reads, (steps, 7).

        The stream is the one `read` would take, so a compiled loop reproduces the same readings.
        """
        if not self.enabled:
            return np.zeros((steps, self._noise.size))
        return self._draws.many(steps)

    def draw(self) -> np.ndarray:
        """
        Return the standard-normal draws of the next read (7,); zeros when disabled.

        Drawn DRAW_BLOCK reads at a time (`DrawsAhead`), the same stream as one call per read.
        """
        if not self.enabled:
            return self._zeros
        return self._draws.one()


SENSED = ("angle", "speed", "pressure_a", "pressure_b", "flow_a", "flow_b", "spool",
          "motor_torque")     # the columns of `plant.measure_joints`, as Measurement names them


@njit(cache=True)
def sensed(value: float, noise_std: float, resolution: float, draw: float) -> float:
    """Return one sensor's reading: value + std * draw, quantised to `resolution` (0: none)."""
    noisy = value + noise_std * draw
    return np.round(noisy / resolution) * resolution if resolution > 0.0 else noisy


class HeelSensor:
    """
    The boat's heel (the crane: the ship's roll) as an IMU gives it.

    Reading k is ``phi(t_k) + bias + noise_std * n_k`` with n_k the k-th draw of its own
    seeded stream (one draw per control step, whether or not a step was read), carried as
    the IMU's orientation quaternion: `reading` returns the angle that quaternion gives
    back, to the last bit what a node decodes from the `heel` message. ``enabled=False``
    (the scenario's ``noise: {enabled: false}``) removes the noise; the bias stays.
    """

    def __init__(self, noise_std: float, bias: float, enabled: bool = True,
                 seed: int = 0) -> None:
        self.noise_std = float(noise_std) if enabled else 0.0
        self.bias = float(bias)
        self.enabled = enabled
        self._rng = np.random.default_rng(seed)
        self._drawn = 0                 # draws taken so far; the last is self._draw
        self._draw = 0.0
        self._draws = DrawsAhead(self._rng)

    def draw_noise(self, steps: int) -> np.ndarray:
        """Return the standard-normal draws of the next `steps` steps (zeros when disabled)."""
        if not self.enabled:
            return np.zeros(steps)
        self._drawn += steps
        return self._draws.many(steps)

    def noise_at(self, step: int) -> float:
        """Return the draw of control step `step` (>= every step asked before)."""
        if not self.enabled:
            return 0.0
        if step == self._drawn:                     # the next step: from the draws made ahead
            self._draw = self._draws.one()
            self._drawn += 1
        elif step > self._drawn:
            self._draw = float(self.draw_noise(step + 1 - self._drawn)[-1])
        elif step != self._drawn - 1:
            raise ValueError(f"heel reading of step {step} asked after step {self._drawn - 1}")
        return self._draw

    def raw(self, true_heel: float, draw: float) -> float:
        """Return the IMU's heel before its quaternion: truth + bias + noise [rad]."""
        return true_heel + self.bias + self.noise_std * draw

    def imu(self, true_heel: float, draw: float) -> tuple[float, tuple[float, float]]:
        """Return the heel the IMU's orientation carries [rad] and that quaternion (x, w)."""
        orientation = heel_orientation(self.raw(true_heel, draw))
        return heel_of_orientation(*orientation), orientation

    def reading(self, true_heel: float, draw: float) -> float:
        """Return the heel the IMU's orientation carries [rad]."""
        return self.imu(true_heel, draw)[0]
