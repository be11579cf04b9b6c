"""
Margins of the sampled loop (docs/DESIGN.md §9): linearised, broken at the valve input.

At an operating point along the move (the noise-free closed loop run to time t), the loop
is linearised as two discrete maps, both by central differences of the very code that runs:

- the truth plant over one control period, ``x_{k+1} = Phi x_k + Gamma u_k``: the compiled
  `plant.advance` with its sub-steps and the valve voltage held (zero-order hold), so the
  spool, both chamber pressures, the 2 Hz hydraulic mode and the 1 ms sample and hold are
  in it exactly; measured ``y = [q, omega, D_m (p_A - p_B)]`` per joint;
- the controller, ``c_{k+1} = F c_k + G y_k``, ``u_k = H c_k + D y_k``: the objects
  `closed_loop.run` uses (`observe` with each joint's observer, `ControlLaw.commands` with
  the inner torque loop and its demand filter), with the observers' and filters' states as
  ``c`` and the reference frozen at its value at t.

The loop is broken at the valve input: ``L(z) = -K(z) P(z)`` (joint j with the other
joints' loops closed). From L on the unit circle: the phase margin at each gain crossover
(the smallest angular distance of L from -1 there), the delay margin (the smallest extra lag
that puts L on -1 at a crossover, over its frequency) [s] (and in control periods), and the gain
margins as the factors k at the valve input where an eigenvalue of the closed loop with
``u = k K y`` leaves the unit circle (above and below 1, found on the eigenvalues, valid
whatever the open loop's own poles). The stability boundary over a truth factor is where the
closed loop's spectral radius crosses 1 as that factor scales the truth plant, relinearised
at the same operating point. The noise-to-valve transfer is the closed loop from sensor
noise to the valve command; its step-to-step RMS for the sensors' white noise follows from
a discrete Lyapunov equation.
"""
from __future__ import annotations

from typing import Any

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from hydro_observer.factory import make_observers, observe
from hydro_observer.protocol import ObserverState
from hydro_plant.plant import HydrostaticPlant, advance
from hydro_plant.scenario import Scenario

from .laws import ControlLaw
from .trajectory import joint_references, references_at

MEASURED = ("angle", "speed", "motor_torque")     # per joint, what the controller reads
# frequency grid of L(e^{j w T}) [rad/s]: from 0.01 rad/s to Nyquist
FREQUENCIES = 2000


@dataclass
class Linearised:
    """The loop at one operating point: plant (Phi, Gamma, C) and controller (F, G, H, D)."""

    time: float                 # s
    Phi: np.ndarray
    Gamma: np.ndarray
    C: np.ndarray
    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    D: np.ndarray
    control_period: float
    u: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(1))   # V at the point
    volt_limit: float = math.inf                                          # V

    def closed_loop(self, gain: float = 1.0) -> np.ndarray:
        """Return the closed loop's transition matrix with a gain k at the valve input."""
        a = self.Phi + gain * self.Gamma @ self.D @ self.C
        b = gain * self.Gamma @ self.H
        return np.block([[a, b], [self.G @ self.C, self.F]])

    def spectral_radius(self, gain: float = 1.0) -> float:
        """Return the largest |eigenvalue| of the closed loop (stable below 1)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_loop(gain)))))

    def loop_gain(self, omega: np.ndarray, joint: int = 0) -> np.ndarray:
        """Return L_j(e^{j w T}) = -K P of joint j broken at its valve input, others closed."""
        n = self.Gamma.shape[1]
        others = [i for i in range(n) if i != joint]
        out = np.empty(omega.size, dtype=complex)
        eye_p, eye_c = np.eye(self.Phi.shape[0]), np.eye(self.F.shape[0])
        for i, w in enumerate(omega):
            z = np.exp(1j * w * self.control_period)
            p = self.C @ np.linalg.solve(z * eye_p - self.Phi, self.Gamma)
            k = self.H @ np.linalg.solve(z * eye_c - self.F, self.G) + self.D
            kp = k @ p                                  # u_out = K P u_in
            t = kp[joint, joint]
            if others:
                oo = kp[np.ix_(others, others)]
                t += kp[joint, others] @ np.linalg.solve(np.eye(len(others)) - oo,
                                                         kp[others, joint])
            out[i] = -t
        return out

    def noise_to_valve(self, noise_std: np.ndarray) -> np.ndarray:
        """
        Return the RMS step-to-step change of each valve command [V] for white sensor noise.

        `noise_std` (3 N,): std per sample of each measured signal (angle, speed, torque per
        joint). Closed loop from y-noise to u, then u_k - u_k-1, by the discrete Lyapunov
        equation.
        """
        acl = self.closed_loop()
        b = np.vstack([self.Gamma @ self.D, self.G])            # noise enters with y
        c = np.hstack([self.D @ self.C, self.H])                # u_k = c s_k + D v_k
        # s_k and u_{k-1} stacked: u_k - u_{k-1} = c s_k + D v_k - u_{k-1}
        m = acl.shape[0]
        n = self.Gamma.shape[1]
        a_aug = np.block([[acl, np.zeros((m, n))], [c, np.zeros((n, n))]])
        b_aug = np.vstack([b, self.D])
        c_aug = np.hstack([c, -np.eye(n)])
        w = np.diag(np.asarray(noise_std, dtype=float) ** 2)
        x = scipy.linalg.solve_discrete_lyapunov(a_aug, b_aug @ w @ b_aug.T)
        var = c_aug @ x @ c_aug.T + self.D @ w @ self.D.T
        return np.sqrt(np.maximum(np.diag(var), 0.0))


@dataclass
class Margins:
    """One law's margins at one operating point, for one joint."""

    time: float                           # s
    gain_margin_dB: float                 # upward: 20 log10 k at instability (inf: none)
    gain_margin_low_dB: float | None      # downward (a loop unstable for smaller gain), or None
    phase_margin_deg: float | None        # smallest, over the gain crossovers (None: none)
    crossover_rad_s: float | None
    delay_margin_s: float | None
    delay_margin_periods: float | None
    spectral_radius: float
    stable: bool
    valve_saturated: bool = False         # at the operating point: the loop is open there

    def as_dict(self) -> dict:
        """Return the figures for JSON (inf as None)."""
        out = dataclasses.asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in out.items()}


# the entries of a law's state (`ControlLaw.get_state`) held, not linearised (the saturation
# direction, off at an operating point; ARC's theta_hat, frozen as adaptive-control margins
# are taken), and the finite-difference steps of the others, in their units (the last axis of
# each entry)
HELD_LAW_STATE = ("blocked", "theta")   # ARC: frozen-parameter margins
LAW_STATE_SCALE = {
    "torque_loops": np.array([1.0, 1.0, 1e-2]),   # filter stages [N*m], pressure integral [Pa*s]
    "integral": np.array([1e-7]),                 # int(e) [rad*s]
    "eso": np.array([1e-6, 1e-5, 1.0]),           # q [rad], q_dot [rad/s], n [N*m]
    "applied": np.array([1.0]),                   # torque [N*m]
    "initialised": np.array([1e-3]),              # ADRC's LESO started (a flag: stays set)
    "theta": np.array([1e-6, 1.0]),               # gravity scale [1], Coulomb level [N*m]
}


class ControllerMap:
    """The controller of `closed_loop.run` as a map on a state vector: (c, y) -> (c', u)."""

    def __init__(self, scenario: Scenario, law: str) -> None:
        scenario = scenario.for_law(law)                # the bandwidths `hydro design` chose
        self.scenario = scenario
        self.law = ControlLaw(law, scenario)
        self.observers = make_observers("nec", scenario) if self.law.needs_observer else []
        self.references = joint_references(scenario)
        self.n = scenario.axes
        self.reference = np.zeros((self.n, 3))
        self.heel = 0.0
        # the law's own state in the vector (`ControlLaw.get_state`), but for the flags a step
        # switches (saturation direction, "started"), which are held as they are
        self._law_layout = [(k, np.shape(v)) for k, v in self.law.get_state().items()
                            if k not in HELD_LAW_STATE]
        # a load-pressure integral that is off (bandwidth 0) never moves: not a state
        self._pressure_integral = any(t.pressure_integral_bandwidth > 0
                                      for t in self.law.torque_loops)

    def state(self) -> np.ndarray:
        """
        Return the present state vector.

        The observers' (estimate and held inputs) and the law's own (`ControlLaw.get_state`:
        the torque loops' filters and integral, the integrator, the LESO, theta_hat).
        """
        parts = []
        for o in self.observers:
            s = o.get_state()
            parts += [*s.x, *s.held]
        law_state = self.law.get_state()
        for key, _ in self._law_layout:
            parts += list(np.ravel(self._moving(key, law_state[key])))
        return np.array(parts, dtype=float)

    def _moving(self, key: str, value: np.ndarray) -> np.ndarray:
        """Return the entries of a law state that move (the torque loops' integral when on)."""
        return value if key != "torque_loops" or self._pressure_integral else value[:, :2]

    def scale(self) -> np.ndarray:
        """Return the finite-difference step of each entry of `state()`, in its unit."""
        parts = []
        for o in self.observers:
            parts += [1e-6, 1e-5, 1.0] + [1.0] * len(o.get_state().held)
        for key, shape in self._law_layout:
            unit = LAW_STATE_SCALE.get(key, np.ones(shape[-1:] if shape else ()))
            parts += list(np.ravel(self._moving(key, np.broadcast_to(unit, shape))))
        return np.array(parts, dtype=float)

    def set_state(self, c: np.ndarray) -> None:
        """Put a state vector of `state()` into the observers and the law."""
        i = 0
        for o in self.observers:
            held = len(o.get_state().held)
            o.set_state(ObserverState(kind=o.name, x=np.array(c[i:i + 3]),
                                      held=tuple(float(v) for v in c[i + 3:i + 3 + held])))
            i += 3 + held
        law_state = self.law.get_state()
        for key, shape in self._law_layout:
            value = np.array(law_state[key], dtype=float)
            moving = self._moving(key, value)
            moving[...] = np.asarray(c[i:i + moving.size], dtype=float).reshape(moving.shape)
            i += moving.size
            law_state[key] = value
        self.law.set_state(law_state)

    def step(self, c: np.ndarray | None, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        One control step from state c and measurements y (3 N,); returns (c', u [V]).

        c None: from the objects as they are (the first step starts the observers and the
        filters on this reading).
        """
        if c is not None:
            self.set_state(c)
        y = np.asarray(y, dtype=float).reshape(self.n, 3)
        readings = self.scenario.nominal.readings(y[:, 0], y[:, 1], y[:, 2], self.heel)
        estimates = ([observe(o, r, 0.0) for o, r in zip(self.observers, readings)]
                     if self.observers else None)
        commands = self.law.commands(readings, estimates, self.reference, self.heel)
        return self.state(), np.array([cmd.volts for cmd in commands])


class PlantMap:
    """The truth plant over one control period: x_{k+1} = advance(x_k, u_k) and y = C x."""

    def __init__(self, scenario: Scenario) -> None:
        self.plant = HydrostaticPlant.for_scenario(dataclasses.replace(scenario, impacts=[]))
        p = self.plant
        self.args = (p.kind, p.mech, p.constants, p.zeros, p.heel, p.impacts)
        self.n = scenario.axes
        self.C = np.zeros((3 * self.n, 6 * self.n))
        for j, d in enumerate(scenario.truth.drives):
            self.C[3 * j, 6 * j] = 1.0
            self.C[3 * j + 1, 6 * j + 1] = 1.0
            self.C[3 * j + 2, 6 * j + 2] = d.displacement
            self.C[3 * j + 2, 6 * j + 3] = -d.displacement

    def step(self, x: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
        """Return the state one control period on."""
        p = self.plant
        kind, mech, cs, zeros, heel, impacts = self.args
        return advance(np.asarray(x, dtype=float), np.asarray(u, dtype=float), t,
                       p.control_period, p.substeps, kind, mech, cs, zeros, heel, impacts, p.sea)


def _jacobian(f, x0: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Central differences of f at x0, steps `scale` per entry."""
    cols = []
    for i in range(x0.size):
        h = np.zeros(x0.size)
        h[i] = scale[i]
        cols.append((f(x0 + h) - f(x0 - h)) / (2.0 * scale[i]))
    return np.array(cols).T


def _plant_scale(n: int) -> np.ndarray:
    return np.tile([1e-6, 1e-5, 1e2, 1e2, 1e-6, 1e-3], n)     # rad, rad/s, Pa, Pa, 1, 1/s


def _controller_scale(cmap: ControllerMap) -> np.ndarray:
    return cmap.scale()


@dataclass
class OperatingPoint:
    """The closed loop's state at a time: plant x, controller c (before the step), u, r."""

    time: float            # s
    x: np.ndarray
    c: np.ndarray
    u: np.ndarray          # V
    reference: np.ndarray  # (joints, 3)
    heel: float            # rad


def operating_points(scenario: Scenario, law: str, times: list[float]) -> list[OperatingPoint]:
    """
    Run the noise-free closed loop to each time [s] and return its operating points.

    The loop of `closed_loop.run` (observers on the measurements, the law, the held valve),
    without sensor noise and quantisation.
    """
    from hydro_plant import dynamics as dyn

    cmap, pmap = ControllerMap(scenario, law), PlantMap(scenario)
    x, c = pmap.plant.state.copy(), None
    dt = scenario.control_period
    wanted = {int(round(t / dt)): t for t in times}
    out = []
    for k in range(max(wanted) + 1):
        t = k * dt
        cmap.reference = references_at(cmap.references, t)
        cmap.heel = dyn.heel_angle(t, pmap.plant.heel)
        before: Any = None if c is None else c.copy()
        c, u = cmap.step(c, pmap.C @ x)
        if k in wanted:
            out.append(OperatingPoint(time=wanted[k], x=x.copy(),
                                      c=c.copy() if before is None else before, u=u.copy(),
                                      reference=cmap.reference.copy(), heel=cmap.heel))
        x = pmap.step(x, u, t)
    return sorted(out, key=lambda p: p.time)


def linearise(scenario: Scenario, law: str, point: OperatingPoint,
              truth: Scenario | None = None) -> Linearised:
    """
    Return the loop linearised at an operating point.

    `truth`: the plant of this scenario (other truth factors) at the same state.
    """
    cmap = ControllerMap(scenario, law)
    cmap.reference, cmap.heel = point.reference, point.heel
    pmap = PlantMap(truth or scenario)
    x, c, u, t = point.x, point.c, point.u, point.time
    phi = _jacobian(lambda v: pmap.step(v, u, t), x, _plant_scale(scenario.axes))
    gamma = _jacobian(lambda v: pmap.step(x, v, t), u, np.full(u.size, 1e-4))
    y = pmap.C @ x
    yscale = np.tile([1e-6, 1e-5, 1.0], scenario.axes)
    cs = _controller_scale(cmap)
    f = _jacobian(lambda v: cmap.step(v, y)[0], c, cs)
    g = _jacobian(lambda v: cmap.step(c, v)[0], y, yscale)
    h = _jacobian(lambda v: cmap.step(v, y)[1], c, cs)
    d = _jacobian(lambda v: cmap.step(c, v)[1], y, yscale)
    return Linearised(time=t, Phi=phi, Gamma=gamma, C=pmap.C, F=f, G=g, H=h, D=d,
                      control_period=scenario.control_period, u=u,
                      volt_limit=min(d.input_voltage_limit for d in scenario.nominal.drives))


def _gain_limit(lin: Linearised, upward: bool) -> float:
    """Return the gain factor at the valve input where the closed loop turns unstable."""
    if lin.spectral_radius(1.0) >= 1.0:
        return 1.0
    lo, hi = 1.0, (1e3 if upward else 1e-3)
    if lin.spectral_radius(hi) < 1.0:
        return math.inf if upward else 0.0
    for _ in range(50):
        mid = math.sqrt(lo * hi)
        if lin.spectral_radius(mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def margins(lin: Linearised, joint: int = 0) -> Margins:
    """Return the margins of joint j's loop at the valve input (see the module)."""
    T = lin.control_period
    omega = np.logspace(-2, math.log10(math.pi / T), FREQUENCIES)
    loop = lin.loop_gain(omega, joint)
    mag = np.abs(loop)
    phase = np.unwrap(np.angle(loop))
    pm, w_gc, delay = None, None, None
    for i in np.nonzero(np.diff(np.sign(mag - 1.0)) != 0)[0]:
        frac = (1.0 - mag[i]) / (mag[i + 1] - mag[i])
        w = omega[i] + frac * (omega[i + 1] - omega[i])
        ph = phase[i] + frac * (phase[i + 1] - phase[i])
        lag = (ph + math.pi) % (2 * math.pi)        # extra lag that puts L on -1 [rad]
        margin = math.degrees(min(lag, 2 * math.pi - lag))
        if pm is None or margin < pm:
            pm, w_gc = margin, w
        delay = lag / w if delay is None else min(delay, lag / w)
    up = _gain_limit(lin, upward=True)
    down = _gain_limit(lin, upward=False)
    rho = lin.spectral_radius()
    return Margins(time=lin.time, gain_margin_dB=20 * math.log10(up) if up > 0 else -math.inf,
                   gain_margin_low_dB=(None if down <= 0 else -20 * math.log10(down)),
                   phase_margin_deg=pm, crossover_rad_s=w_gc, delay_margin_s=delay,
                   delay_margin_periods=None if delay is None else delay / T,
                   spectral_radius=rho, stable=rho < 1.0,
                   valve_saturated=bool(np.any(np.abs(lin.u) >= lin.volt_limit)))


def boundary(scenario: Scenario, law: str, point: OperatingPoint, factor: str, low: float,
             high: float) -> float | None:
    """
    Return the truth `factor` between low and high where the closed loop turns unstable.

    Bisection on the spectral radius, the controller and the operating point fixed; None
    when it does not change stability in the interval.
    """
    def stable(value: float) -> bool:
        truth = scenario.with_truth(**{factor: value})
        return linearise(scenario, law, point, truth=truth).spectral_radius() < 1.0

    s_lo = stable(low)
    if s_lo == stable(high):
        return None
    a, b = low, high
    while b / a > 1.002:
        mid = math.sqrt(a * b)
        if stable(mid) == s_lo:
            a = mid
        else:
            b = mid
    return math.sqrt(a * b)


# the margins the design rule asks for at every corner (issue 16)
REQUIRED = {"gain_margin_dB": 6.0, "phase_margin_deg": 30.0, "delay_margin_periods": 2.0}
BOUNDARY_SPANS = {"inertia_factor": (0.1, 10.0), "payload_factor": (0.1, 10.0),
                  "friction_factor": (0.01, 20.0)}


def move_times(scenario: Scenario,
               fractions: tuple[float, ...] = (0.25, 0.5, 0.75)) -> list[float]:
    """
    Return operating times along the move [s].

    Fractions of the window where some joint's reference speed is at least 30 % of its peak
    (the drive moving: friction off its stick point, the linearisation smooth).
    """
    refs = joint_references(scenario)
    t = np.arange(0.0, scenario.duration, scenario.control_period)
    speed = np.abs(np.array([[r.sample(float(x))[1] for r in refs] for x in t[::10]]))
    moving = np.any(speed >= 0.3 * np.maximum(speed.max(axis=0), 1e-12), axis=1)
    if not moving.any() or speed.max() <= 1e-9:
        return [0.5 * scenario.duration]          # no move: one point, mid-run
    idx = np.nonzero(moving)[0]
    start, end = t[::10][idx[0]], t[::10][idx[-1]]
    dt = scenario.control_period
    return [round((start + f * (end - start)) / dt) * dt for f in fractions]


def sensor_noise(scenario: Scenario) -> np.ndarray:
    """Return the std per sample of each measured signal (angle, speed, torque per joint)."""
    out = []
    for d in scenario.truth.drives:
        angle = max(d.angle_noise, d.angle_resolution / math.sqrt(12.0))
        speed = max(d.speed_noise, d.speed_resolution / math.sqrt(12.0))
        pressure = max(d.pressure_noise, d.pressure_resolution / math.sqrt(12.0))
        out += [angle, speed, d.displacement * math.sqrt(2.0) * pressure]
    return np.array(out) if scenario.noise else np.zeros(len(out))


def margin_score(m: dict) -> float:
    """
    Return the smallest of GM / 6 dB, PM / 30 deg, DM / 2 periods (0 if unstable).

    One number for "how far from the required margins" (below 1: short), so that the worst
    point of a move is the one nearest to failing on any margin, not only on gain.
    """
    if not m["stable"] or m.get("valve_saturated"):
        return 0.0
    parts = [(m["gain_margin_dB"] if m["gain_margin_dB"] is not None else math.inf)
             / REQUIRED["gain_margin_dB"]]
    if m["phase_margin_deg"] is not None:
        parts.append(m["phase_margin_deg"] / REQUIRED["phase_margin_deg"])
    if m["delay_margin_periods"] is not None:
        parts.append(m["delay_margin_periods"] / REQUIRED["delay_margin_periods"])
    return max(0.0, min(parts))


def meets(m: Margins) -> list[str]:
    """Return what falls short of `REQUIRED` (empty: the margins hold)."""
    short = []
    if m.valve_saturated:
        short.append("valve saturated at the operating point (the loop is open there: it "
                     "chatters)")
    if not m.stable:
        short.append(f"unstable (spectral radius {m.spectral_radius:.4f})")
    if m.gain_margin_dB < REQUIRED["gain_margin_dB"]:
        short.append(f"gain margin {m.gain_margin_dB:.1f} dB < 6 dB")
    if m.phase_margin_deg is not None and m.phase_margin_deg < REQUIRED["phase_margin_deg"]:
        short.append(f"phase margin {m.phase_margin_deg:.1f} deg < 30 deg")
    if (m.delay_margin_periods is not None
            and m.delay_margin_periods < REQUIRED["delay_margin_periods"]):
        short.append(f"delay margin {m.delay_margin_periods:.2f} periods < 2")
    return short


def analyse(scenario: Scenario, law: str, times: list[float] | None = None,
            boundaries: bool = True) -> dict:
    """Return `_analyse` (below), quiet about the ill-conditioned solves of unstable loops."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        return _analyse(scenario.for_law(law), law, times, boundaries)


def _analyse(scenario: Scenario, law: str, times: list[float] | None,
             boundaries: bool) -> dict:
    """
    Return one law's margins per joint at each time, the worst, the boundaries and the noise.

    Boundaries are over each truth factor that applies, at the middle operating point, both
    below and above 1 (None where the loop stays stable over the span).
    """
    times = move_times(scenario) if times is None else sorted(times)
    points = operating_points(scenario, law, times)
    lins = [linearise(scenario, law, p) for p in points]
    per_joint = {}
    for j, name in enumerate(scenario.joint_names):
        rows = [margins(lin, j) for lin in lins]
        # nearest to failing on any margin (gain alone missed a 30.4 deg phase margin)
        worst = min(rows, key=lambda m: (margin_score(m.as_dict()), m.stable, m.gain_margin_dB))
        per_joint[name] = {"points": [m.as_dict() for m in rows], "worst": worst.as_dict(),
                           "short_of_required": meets(worst)}
    middle = points[len(points) // 2]
    out: dict[str, Any] = {"law": law, "times_s": times, "joints": per_joint,
                           "noise_to_valve_V": {}, "boundaries": {}}
    lin = lins[len(lins) // 2]
    std = sensor_noise(scenario)
    for k, channel in enumerate(MEASURED):
        only = np.zeros_like(std)
        only[k::3] = std[k::3]
        out["noise_to_valve_V"][channel] = [float(v) for v in lin.noise_to_valve(only)]
    out["noise_to_valve_V"]["all"] = [float(v) for v in lin.noise_to_valve(std)]
    if boundaries:
        for factor in (f for f in BOUNDARY_SPANS if f in scenario.nominal.truth_factors):
            low, high = BOUNDARY_SPANS[factor]
            nominal = float(scenario.truth_factors.get(factor, 1.0))
            out["boundaries"][factor] = {
                "below": boundary(scenario, law, middle, factor, low, nominal),
                "above": boundary(scenario, law, middle, factor, nominal, high)}
        inertia = out["boundaries"].get("inertia_factor")
        if inertia and scenario.axes == 1:
            m0 = float(scenario.nominal_inertias[0])
            ratio = lambda f: (None if f is None else     # noqa: E731
                               scenario.with_truth(inertia_factor=f).truth.drives[0].inertia / m0)
            out["inertia_boundary_J_over_M0"] = {k: ratio(v) for k, v in inertia.items()}
    return out


def loop_gain_at(scenario: Scenario, law: str, time: float | None = None,
                 joint: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Return (omega [rad/s], L(e^{j omega T})) of a law's loop at one operating time."""
    times = move_times(scenario)
    t = times[len(times) // 2] if time is None else time
    (point,) = operating_points(scenario, law, [t])
    lin = linearise(scenario, law, point)
    omega = np.logspace(-2, math.log10(math.pi / scenario.control_period), FREQUENCIES)
    return omega, lin.loop_gain(omega, joint)
