"""
Reference trajectories q_d(t), q_dot_d(t), q_ddot_d(t) for the cant angle, within limits.

Kinds: ``step`` (a smoothed step: a quintic as short as the limits allow), ``ramp``
(constant speed with parabolic blends), ``quintic`` (point to point in a given time),
``sine`` (faded in over one period) and ``tack`` (cant from one side to the other, then
hold). Every profile is checked against the cant, speed and acceleration limits when it
is built; a move that would exceed them is slowed down to fit, never clipped, so the
derivatives stay consistent. `sample` additionally clamps, which for a built profile
never acts: it is the last guard for any request.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KINDS = ("step", "ramp", "quintic", "sine", "tack")


@dataclass(frozen=True)
class Limits:
    angle: float          # |q_d| <= angle [rad]
    speed: float          # |q_dot_d| <= speed [rad/s]
    acceleration: float   # |q_ddot_d| <= acceleration [rad/s^2]


# VO70-like: 80 deg side to side in ~10 s peaks near 0.26 rad/s; 2 deg clear of the end stops
DEFAULT_LIMITS = Limits(angle=math.radians(38.0), speed=0.30, acceleration=0.30)


@dataclass(frozen=True)
class Reference:
    """One sample of the reference: angle [rad], speed [rad/s], acceleration [rad/s^2]."""

    angle: float
    speed: float
    acceleration: float


def _quintic(tau: float) -> tuple[float, float, float]:
    """Minimum-jerk blend s(tau), s'(tau), s''(tau) for tau in [0, 1]."""
    tau = min(max(tau, 0.0), 1.0)
    s = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    ds = 30 * tau ** 2 * (1 - tau) ** 2
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
    return s, ds, dds


QUINTIC_PEAK_SPEED = 15.0 / 8.0                # max s' of the quintic blend
QUINTIC_PEAK_ACCEL = 10.0 / math.sqrt(3.0)     # max |s''|


class Trajectory:
    """A reference profile; build with `make_trajectory`."""

    def __init__(self, kind: str, limits: Limits, **spec: float) -> None:
        self.kind, self.limits, self.spec = kind, limits, spec
        self.adjusted: list[str] = []

    def sample(self, t: float) -> Reference:
        q, w, a = self._raw(t)
        lim = self.limits
        return Reference(angle=min(max(q, -lim.angle), lim.angle),
                         speed=min(max(w, -lim.speed), lim.speed),
                         acceleration=min(max(a, -lim.acceleration), lim.acceleration))

    def _raw(self, t: float) -> tuple[float, float, float]:  # pragma: no cover - overridden
        raise NotImplementedError


class PointToPoint(Trajectory):
    """
    Quintic from `start` to `end` [rad].

    It begins at `start_time` and lasts `move_time` [s].
    """

    def __init__(self, kind: str, limits: Limits, start: float, end: float, start_time: float,
                 move_time: float) -> None:
        super().__init__(kind, limits, start=start, end=end, start_time=start_time,
                         move_time=move_time)
        for name, value in (("start", start), ("end", end)):
            if abs(value) > limits.angle:
                raise ValueError(f"trajectory {name} {math.degrees(value):.1f} deg is beyond the "
                                 f"cant limit +/-{math.degrees(limits.angle):.1f} deg")
        distance = abs(end - start)
        needed = max(move_time, QUINTIC_PEAK_SPEED * distance / limits.speed,
                     math.sqrt(QUINTIC_PEAK_ACCEL * distance / limits.acceleration) if distance
                     else 0.0)
        if needed > move_time * (1 + 1e-12):
            self.adjusted.append(f"move_time {move_time:g} s -> {needed:.3g} s to respect the "
                                 f"speed and acceleration limits")
        self.start, self.end, self.t0, self.duration = start, end, start_time, max(needed, 1e-6)

    def _raw(self, t: float) -> tuple[float, float, float]:
        s, ds, dds = _quintic((t - self.t0) / self.duration)
        d, T = self.end - self.start, self.duration
        return self.start + d * s, d * ds / T, d * dds / T ** 2


class Ramp(Trajectory):
    """
    From `start` to `end` at constant `speed` [rad/s].

    With parabolic blends at the limits' acceleration.
    """

    def __init__(self, limits: Limits, start: float, end: float, start_time: float,
                 speed: float) -> None:
        super().__init__("ramp", limits, start=start, end=end, start_time=start_time, speed=speed)
        if abs(end) > limits.angle or abs(start) > limits.angle:
            raise ValueError("ramp start and end must be within the cant limit")
        v = min(abs(speed), limits.speed)
        if v <= 0:
            raise ValueError("ramp speed must be > 0 rad/s")
        if v < abs(speed):
            self.adjusted.append(f"speed {speed:g} rad/s -> {v:g} rad/s (speed limit)")
        a, d = limits.acceleration, abs(end - start)
        if v * v / a > d:          # no cruise phase: triangular profile
            v = math.sqrt(a * d)
        self.start, self.sign, self.t0, self.v, self.a = (start, math.copysign(1.0, end - start),
                                                          start_time, v, a)
        self.t_blend = v / a
        self.t_cruise = (d - v * v / a) / v if v > 0 else 0.0

    def _raw(self, t: float) -> tuple[float, float, float]:
        tau, v, a, tb, tc = t - self.t0, self.v, self.a, self.t_blend, self.t_cruise
        if tau <= 0:
            q, w, acc = 0.0, 0.0, 0.0
        elif tau < tb:
            q, w, acc = 0.5 * a * tau ** 2, a * tau, a
        elif tau < tb + tc:
            q, w, acc = 0.5 * a * tb ** 2 + v * (tau - tb), v, 0.0
        elif tau < 2 * tb + tc:
            r = tau - tb - tc
            q, w, acc = 0.5 * a * tb ** 2 + v * tc + v * r - 0.5 * a * r ** 2, v - a * r, -a
        else:
            q, w, acc = a * tb ** 2 + v * tc, 0.0, 0.0
        return self.start + self.sign * q, self.sign * w, self.sign * acc


class Sine(Trajectory):
    """offset + amplitude sin(2 pi (t - start_time) / period), faded in over the first period."""

    def __init__(self, limits: Limits, offset: float, amplitude: float, period: float,
                 start_time: float) -> None:
        super().__init__("sine", limits, offset=offset, amplitude=amplitude, period=period,
                         start_time=start_time)
        if period <= 0:
            raise ValueError("sine period must be > 0 s")
        if abs(offset) + abs(amplitude) > limits.angle:
            raise ValueError("sine offset + amplitude exceeds the cant limit")
        w = 2 * math.pi / period
        # with the fade-in the peaks are at most ~1.6x (speed) and ~3x (acceleration) the plain
        # sine's
        need = max(1.6 * abs(amplitude) * w / limits.speed,
                   math.sqrt(3.0 * abs(amplitude) * w * w / limits.acceleration))
        if need > 1.0:
            self.adjusted.append(f"period {period:g} s -> {period * need:.3g} s to respect the "
                                 "limits")
            period *= need
        self.offset, self.amp, self.period, self.t0 = offset, amplitude, period, start_time

    def _raw(self, t: float) -> tuple[float, float, float]:
        tau = t - self.t0
        if tau <= 0:
            return self.offset, 0.0, 0.0
        w = 2 * math.pi / self.period
        e, de, dde = _quintic(tau / self.period)
        de, dde = de / self.period, dde / self.period ** 2
        s, c = math.sin(w * tau), math.cos(w * tau)
        A = self.amp
        return (self.offset + A * e * s, A * (de * s + e * w * c),
                A * (dde * s + 2 * de * w * c - e * w * w * s))


def make_trajectory(spec: dict, limits: Limits = DEFAULT_LIMITS) -> Trajectory:
    """Build a trajectory from a scenario's ``trajectory:`` mapping (angles in degrees there)."""
    spec = dict(spec)
    kind = spec.pop("kind", None)
    rad = math.radians
    allowed = {
        "step": {"start_deg": 0.0, "end_deg": None, "start_time": 0.5},
        "quintic": {"start_deg": 0.0, "end_deg": None, "start_time": 0.5, "move_time": None},
        "tack": {"start_deg": None, "end_deg": None, "start_time": 0.5, "move_time": 10.0},
        "ramp": {"start_deg": 0.0, "end_deg": None, "start_time": 0.5, "speed_deg_s": None},
        "sine": {"offset_deg": 0.0, "amplitude_deg": None, "period": None, "start_time": 0.5},
    }
    if kind not in allowed:
        raise ValueError(f"trajectory kind must be one of {', '.join(KINDS)}, got {kind!r}")
    unknown = sorted(set(spec) - set(allowed[kind]))
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(unknown)} for trajectory kind {kind!r}; "
                         f"allowed: {', '.join(allowed[kind])}")
    values = {}
    for key, default in allowed[kind].items():
        value = spec.get(key, default)
        if value is None:
            raise ValueError(f"trajectory kind {kind!r} needs '{key}'")
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value)):
            raise ValueError(f"trajectory '{key}' must be a number, got {value!r}")
        values[key] = float(value)
    if kind == "step":
        return PointToPoint("step", limits, rad(values["start_deg"]), rad(values["end_deg"]),
                            values["start_time"], 0.0)
    if kind in ("quintic", "tack"):
        return PointToPoint(kind, limits, rad(values["start_deg"]), rad(values["end_deg"]),
                            values["start_time"],
                            values["move_time"])
    if kind == "ramp":
        return Ramp(limits, rad(values["start_deg"]), rad(values["end_deg"]), values["start_time"],
                    rad(values["speed_deg_s"]))
    return Sine(limits, rad(values["offset_deg"]), rad(values["amplitude_deg"]), values["period"],
                values["start_time"])


def sample_array(trajectory: Trajectory, times: np.ndarray) -> np.ndarray:
    """(len(times), 3) array of [q_d, q_dot_d, q_ddot_d]."""
    return np.array([[r.angle, r.speed, r.acceleration] for r in map(trajectory.sample, times)])


REFERENCE_MARGIN = math.radians(2.0)     # references stay this far inside each joint's end stops


def joint_limits(cant_limit: float) -> Limits:
    """
    Return a joint's reference limits.

    2 deg inside its end stops, DEFAULT_LIMITS' speed and acceleration.
    """
    return Limits(angle=cant_limit - REFERENCE_MARGIN, speed=DEFAULT_LIMITS.speed,
                  acceleration=DEFAULT_LIMITS.acceleration)


class JointReference:
    """
    A joint's reference in joint angles.

    The trajectory is built in the drive's hydraulic coordinate (angle - zero) against the drive's
    stops, then shifted back.
    """

    def __init__(self, spec: dict, zero: float, cant_limit: float) -> None:
        shifted = dict(spec)
        if zero != 0.0:
            for key in ("start_deg", "end_deg", "offset_deg"):
                if key in shifted:
                    shifted[key] = float(shifted[key]) - math.degrees(zero)
        self.zero = zero
        self.trajectory: Trajectory = make_trajectory(shifted, joint_limits(cant_limit))

    @property
    def adjusted(self) -> list[str]:
        return self.trajectory.adjusted

    def sample(self, t: float) -> tuple[float, float, float]:
        """(q_d [rad], q_dot_d [rad/s], q_ddot_d [rad/s^2]) at sim time t [s]."""
        r = self.trajectory.sample(t)
        return r.angle + self.zero, r.speed, r.acceleration


def joint_references(scenario, specs: dict | None = None) -> list[JointReference]:
    """
    Return one reference per joint of a scenario, from its trajectory mappings.

    Or from `specs`, the same form: joint name -> mapping.
    """
    specs = scenario.trajectory if specs is None else specs
    return [JointReference(specs[j.name], j.zero_angle, j.drive.cant_limit)
            for j in scenario.nominal.joints]


def references_at(references: list[JointReference], t: float) -> np.ndarray:
    """(joints, 3) rows of [q_d, q_dot_d, q_ddot_d] at sim time t."""
    return np.array([r.sample(t) for r in references])
