"""
Identify the nominal model of a hydrostatic drive from recorded runs (no truth needed).

From the measured angle q, speed omega, both chamber pressures p_A, p_B, the spool s and the
measured heel phi (what a real keel's sensors give), two least-squares problems:

- the rigid body (paper eq. 55): the motor torque of the measured pressures,
  ``D_m (p_A - p_B) = J q_ddot + m g l sin(q - phi) + T_fric(omega) + c_h omega |omega|``, with
  the Armstrong friction of `dynamics.friction_torque` (Coulomb level per direction, Stribeck
  peak, viscous; linear in the levels for a Stribeck speed, which a profile search finds);
- the chambers (eq. 57-58), per chamber,
  ``V_A(q) / beta dp_A/dt = k_v g_A(s, p_A) - D_m omega - C_i p_L - C_e p_A`` and the mirror for B,
  with ``g`` the four-land orifice law of `dynamics.flows` per unit land coefficient: the valve's
  land coefficient k_v (its flow gain), 1/beta (the effective bulk modulus) and both leakages.

D_m, the chamber volumes, supply and tank pressure, the underlap and the distance of the centre of
gravity are the nominal set's (geometry a drawing gives; m g l is identified as one number, written
as the keel mass at the nominal distance). q_ddot and dp/dt come from Savitzky-Golay
differentiation, every regressor through the same filter. Confidence intervals (95 %) are those
of the regression covariance with the residuals' correlation time counted (filtered residuals
are not independent sample to sample). A parameter the run did not excite (its interval wider
than half its value) keeps the nominal value with a warning; a run that leaves the gravity moment
or the inertia undetermined (a hold) is refused (`ExcitationError`). Short gaps where a recorder
lost samples are filled, long ones cut the series (`segments`).

This module: the recordings, their filtering, the regressions and estimates, and the single
joint (the keel, `identify_joint`). The crane is `arm_identification` (it reuses the joint-level
helpers here, underscores and all), the keel's parameter file `identified_params`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from scipy.signal import savgol_filter

from ..parameters import SCHEMA, PlantParameters

Z95 = 1.959964                       # two-sided 95 % normal quantile
NOT_EXCITED = 0.5                    # a 95 % half-width above this share of |value|: not excited
MIN_DURATION = 2.0                   # s of usable samples, at least
STRIBECK_GRID = np.geomspace(1e-3, 0.2, 31)   # rad/s: the profile search of the Stribeck speed
ESSENTIAL = ("gravity_moment", "inertia")     # without these a design cannot start


class ExcitationError(ValueError):
    """The run does not inform the model (a hold, too short): nothing identified."""


@dataclass
class JointRecording:
    """
    One joint's measured signals, one sample per control step.

    SI: time [s], angle [rad], speed [rad/s], pressures gauge [Pa], spool travel [1], valve
    command [V] and the measured heel [rad] (zeros for a joint without one).
    """

    time: np.ndarray
    angle: np.ndarray
    speed: np.ndarray
    pressure_a: np.ndarray
    pressure_b: np.ndarray
    spool: np.ndarray
    valve_volts: np.ndarray
    heel: np.ndarray

    def __post_init__(self) -> None:
        names = RECORDED
        arrays = [np.asarray(getattr(self, n), dtype=float) for n in names]
        if len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 1:
            raise ValueError("a JointRecording needs equally long 1-D signals")
        keep = np.all([np.isfinite(a) for a in arrays], axis=0)
        for n, a in zip(names, arrays):
            setattr(self, n, a[keep])


@dataclass
class Estimate:
    """One identified quantity: value and 95 % half-width in `unit`, what informed it."""

    value: float
    ci95: float
    unit: str
    excitation: str
    excited: bool = True
    note: str = ""

    def as_dict(self) -> dict:
        return {"value": self.value, "ci95": self.ci95, "unit": self.unit,
                "excitation": self.excitation, "excited": self.excited, "note": self.note}


@dataclass
class JointIdentification:
    """The estimates of one joint and the parameter set they make (`values`: schema keys)."""

    joint: str
    estimates: dict[str, Estimate]
    values: dict[str, float]
    warnings: list[str] = field(default_factory=list)
    samples: int = 0
    fit: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"joint": self.joint, "samples": self.samples, "warnings": list(self.warnings),
                "fit": dict(self.fit),
                "estimates": {k: e.as_dict() for k, e in self.estimates.items()}}


def _window(dt: float, seconds: float) -> int:
    return max(7, int(round(seconds / dt)) | 1)


def _correlation_time(residual: np.ndarray, max_lag: int) -> float:
    """Return 1 + 2 sum rho_k over the positive autocorrelations of `residual` (samples, >= 1)."""
    r = residual - residual.mean()
    var = float(r @ r)
    if var <= 0.0:
        return 1.0
    tau = 1.0
    for k in range(1, max_lag):
        rho = float(r[:-k] @ r[k:]) / var
        if rho <= 0.05:
            break
        tau += 2.0 * rho
    return tau


@dataclass
class Regression:
    """Least squares y = X theta with the covariance of theta; columns scaled for conditioning."""

    theta: np.ndarray
    ci95: np.ndarray
    residual_rms: float
    condition: float
    correlation_samples: float
    ssr: float

    @classmethod
    def fit(cls, X: np.ndarray, y: np.ndarray, max_lag: int) -> "Regression":
        scale = np.sqrt(np.mean(X ** 2, axis=0))
        scale[scale == 0.0] = 1.0
        Xs = X / scale
        theta_s, *_ = np.linalg.lstsq(Xs, y, rcond=None)
        residual = y - Xs @ theta_s
        n, m = Xs.shape
        sigma2 = float(residual @ residual) / max(n - m, 1)
        tau = _correlation_time(residual, max_lag)
        singular = np.linalg.svd(Xs, compute_uv=False)
        condition = float(singular[0] / singular[-1]) if singular[-1] > 0 else math.inf
        try:
            cov = np.linalg.inv(Xs.T @ Xs) * sigma2 * tau
            ci = Z95 * np.sqrt(np.clip(np.diag(cov), 0.0, None))
        except np.linalg.LinAlgError:
            ci = np.full(m, math.inf)
        return cls(theta=theta_s / scale, ci95=ci / scale, residual_rms=math.sqrt(sigma2),
                   condition=condition, correlation_samples=tau,
                   ssr=float(residual @ residual))


def land_flows(spool: np.ndarray, pressure_a: np.ndarray, pressure_b: np.ndarray,
               drive: PlantParameters) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the valve's flows into A and out of B per unit land coefficient [sqrt(Pa)].

    The four-land underlapped valve of `dynamics.flows` with the drive's underlap, supply and
    tank pressure: Q_A = k_v g_A, Q_B,out = k_v g_B.
    """
    from ..dynamics import constants, orifice

    c = constants(drive)
    s = np.clip(spool, -1.0, 1.0)
    open_pos, open_neg = np.maximum(c.underlap + s, 0.0), np.maximum(c.underlap - s, 0.0)
    g_a = (open_pos * orifice(c.p_supply - pressure_a, c)
           - open_neg * orifice(pressure_a - c.p_tank, c))
    g_b = (open_pos * orifice(pressure_b - c.p_tank, c)
           - open_neg * orifice(c.p_supply - pressure_b, c))
    return g_a, g_b


def friction_columns(speed: np.ndarray, stribeck_velocity: float,
                     smoothing_velocity: float) -> np.ndarray:
    """
    Return the regressors of `dynamics.friction_torque`'s levels at the speeds.

    Columns: Coulomb level positive, negative, static (Stribeck peak), viscous: the friction is
    their product with (coulomb_friction_positive, _negative, static_friction, viscous_friction).
    """
    sgn = np.tanh(speed / smoothing_velocity)
    e = np.exp(-(speed / stribeck_velocity) ** 2)
    return np.column_stack([0.5 * (1.0 + sgn) * sgn * (1.0 - e),
                            0.5 * (1.0 - sgn) * sgn * (1.0 - e), e * sgn, speed])


@dataclass
class _Smoothed:
    """
    The regression's signals, every one through the same Savitzky-Golay filter.

    Nonlinear regressors (gravity's sine, the orifice flows, friction) are computed sample by
    sample from the recorded signals and then filtered, so the filtered equation holds as the
    raw one does (the equations are linear in the parameters).
    """

    angle: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    pressure_a: np.ndarray
    pressure_b: np.ndarray
    dpa: np.ndarray
    dpb: np.ndarray
    spool: np.ndarray
    heel: np.ndarray               # the IMU's (the crane: the deck's roll) [rad]
    gravity: np.ndarray            # sin(q - phi)
    flow_a: np.ndarray             # g_A of `land_flows`
    flow_b: np.ndarray
    friction: np.ndarray           # (STRIBECK_GRID, samples, 4): `friction_columns` per speed


def _smooth(rec: JointRecording, drive: PlantParameters, dt: float, window: int,
            decimate: int) -> _Smoothed:
    def sg(x, deriv=0):
        return savgol_filter(x, window, 3, deriv=deriv, delta=dt, axis=-1)
    half = window // 2
    cut = slice(half, len(rec.time) - half, decimate)
    g_a, g_b = land_flows(rec.spool, rec.pressure_a, rec.pressure_b, drive)
    # the speed for friction's sign: lightly smoothed (the sensor's noise is the tanh's width)
    speed = savgol_filter(rec.speed, _window(dt, 0.011), 2)
    friction = np.stack([friction_columns(speed, ws, drive.friction_smoothing_velocity).T
                         for ws in STRIBECK_GRID])
    return _Smoothed(angle=sg(rec.angle)[cut], speed=sg(rec.speed)[cut],
                     accel=sg(rec.speed, 1)[cut], pressure_a=sg(rec.pressure_a)[cut],
                     pressure_b=sg(rec.pressure_b)[cut], dpa=sg(rec.pressure_a, 1)[cut],
                     dpb=sg(rec.pressure_b, 1)[cut], spool=sg(rec.spool)[cut],
                     heel=sg(rec.heel)[cut], gravity=sg(np.sin(rec.angle - rec.heel))[cut],
                     flow_a=sg(g_a)[cut],
                     flow_b=sg(g_b)[cut],
                     friction=np.transpose(sg(friction)[:, :, cut], (0, 2, 1)))


def _usable(d: _Smoothed, drive: PlantParameters) -> np.ndarray:
    """Return the samples off the end stops, below the relief and above tank pressure."""
    margin = math.radians(1.0)
    ok = np.abs(d.angle) < drive.cant_limit - margin
    for p in (d.pressure_a, d.pressure_b):
        ok &= (p < drive.relief_pressure - 2.0 * drive.relief_override) & (
            p > drive.tank_pressure + 2e5)
    return ok


def _excitation_texts(d: _Smoothed, drive: PlantParameters) -> dict[str, str]:
    w = d.speed
    moving = np.abs(w) > 5.0 * drive.friction_smoothing_velocity
    dt_share = 1.0 / max(len(w), 1)
    return {
        "gravity_moment": f"angle {math.degrees(d.angle.min()):.1f} to "
                          f"{math.degrees(d.angle.max()):.1f} deg",
        "inertia": f"rms acceleration {np.sqrt(np.mean(d.accel ** 2)):.3g} rad/s^2",
        "coulomb_friction_positive": f"{100 * np.mean(w > 0.01):.0f} % of the run at "
                                     "speed > +0.01 rad/s",
        "coulomb_friction_negative": f"{100 * np.mean(w < -0.01):.0f} % of the run at "
                                     "speed < -0.01 rad/s",
        "static_friction": f"{100 * dt_share * np.sum(moving & (np.abs(w) < 0.02)):.1f} % of the "
                           "run moving slower than 0.02 rad/s",
        "stribeck_velocity": "profile of the friction fit over 1e-3 to 0.2 rad/s",
        "viscous_friction": f"speed {w.min():.3f} to {w.max():.3f} rad/s",
        "valve_flow_coefficient": f"rms spool {np.sqrt(np.mean(d.spool ** 2)):.3g}",
        "effective_bulk_modulus":
            f"rms dp/dt {np.sqrt(np.mean(d.dpa ** 2 + d.dpb ** 2) / 2) / 1e5:.3g} bar/s",
        "internal_leakage": f"load pressure {(d.pressure_a - d.pressure_b).min() / 1e5:.0f} to "
                            f"{(d.pressure_a - d.pressure_b).max() / 1e5:.0f} bar",
        "external_leakage":
            f"chamber pressures {min(d.pressure_a.min(), d.pressure_b.min()) / 1e5:.0f} to "
            f"{max(d.pressure_a.max(), d.pressure_b.max()) / 1e5:.0f} bar",
    }


MECHANICS = ("inertia", "gravity_moment", "coulomb_friction_positive", "coulomb_friction_negative",
             "static_friction", "viscous_friction")
MECHANICS_UNITS = ("kg*m^2", "N*m", "N*m", "N*m", "N*m", "N*m*s/rad")
HYDRAULICS = ("valve_flow_coefficient", "compliance", "internal_leakage", "external_leakage")


def _mechanics_fit(d: _Smoothed, drive: PlantParameters, nominal: dict[str, float],
                   fixed: set[str], max_lag: int) -> tuple[Regression, list[str], float, float]:
    """Return the regression of the free mechanics parameters at the best Stribeck speed."""
    torque = drive.displacement * (d.pressure_a - d.pressure_b)
    free = [k for k in MECHANICS if k not in fixed]
    best = None
    profile = []
    for ws, friction in zip(STRIBECK_GRID, d.friction):
        cols = dict(zip(MECHANICS, [d.accel, d.gravity, *friction.T]))
        # the fin's quadratic damping is the nominal set's (hydrodynamics, not identified here)
        y = (torque - drive.hydro_damping * d.speed * np.abs(d.speed)
             - sum(nominal[k] * cols[k] for k in fixed))
        reg = Regression.fit(np.column_stack([cols[k] for k in free]), y, max_lag)
        profile.append(reg.ssr)
        if best is None or reg.ssr < best[0].ssr:
            best = (reg, ws)
    assert best is not None                    # at least one window was fitted
    reg, ws = best
    return reg, free, float(ws), _profile_half(profile, reg, len(torque))


def _kept(d: _Smoothed, keep: np.ndarray) -> dict[str, np.ndarray]:
    """Return the fields of `d` at the samples `keep` selects (friction: along its samples)."""
    return {k: (getattr(d, k)[:, keep] if k == "friction" else getattr(d, k)[keep])
            for k in d.__dataclass_fields__}


def _profile_half(ssr: Sequence[float], best: Regression, rows: int) -> float:
    """
    Return the half-width of the Stribeck speed's interval from the profile over STRIBECK_GRID.

    Where the profile's log-likelihood is within 1.92 of its best (rows over the residuals'
    correlation time are the independent samples).
    """
    n_eff = rows / best.correlation_samples
    inside = STRIBECK_GRID[n_eff * np.log(np.array(ssr) / best.ssr) < 3.84]
    return float(0.5 * (inside.max() - inside.min())) if inside.size else math.inf


def _hydraulics_fit(d: _Smoothed, drive: PlantParameters, nominal: Mapping[str, float],
                    fixed: set[str], max_lag: int) -> tuple[Regression, list[str]]:
    g_a, g_b = d.flow_a, d.flow_b
    va = drive.chamber_volume_a + drive.displacement * d.angle
    vb = drive.chamber_volume_b - drive.displacement * d.angle
    # 1/beta(p) = a(p)/beta_oil + b(p), the nominal entrained air's share (`compliance_terms`)
    a_a, b_a = compliance_terms(drive, d.pressure_a)
    a_b, b_b = compliance_terms(drive, d.pressure_b)
    pl = d.pressure_a - d.pressure_b
    flow = drive.displacement * d.speed
    # D_m omega = k_v g_A - C_i p_L - C_e p_A - V_A/beta dp_A/dt (eq. 57)
    #           = k_v g_B - C_i p_L + C_e p_B + V_B/beta dp_B/dt (eq. 58)
    cols = {"valve_flow_coefficient": np.concatenate([g_a, g_b]),
            "compliance": np.concatenate([-va * d.dpa * a_a, vb * d.dpb * a_b]),
            "internal_leakage": np.concatenate([-pl, -pl]),
            "external_leakage": np.concatenate([-d.pressure_a, d.pressure_b])}
    air = np.concatenate([-va * d.dpa * b_a, vb * d.dpb * b_b])
    y = np.concatenate([flow, flow]) - air - sum(nominal[k] * cols[k] for k in fixed)
    free = [k for k in HYDRAULICS if k not in fixed]
    return Regression.fit(np.column_stack([cols[k] for k in free]), y, max_lag), free


def compliance_terms(drive: PlantParameters,
                     pressure: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return (a, b) with 1/beta(p) = a / beta_oil + b [1/Pa] at gauge pressures `pressure`.

    `dynamics.bulk_modulus` with the drive's entrained air (fraction, polytropic index), so the
    oil's modulus enters linearly.
    """
    p_abs = np.maximum(np.asarray(pressure, dtype=float) + drive.atmospheric_pressure, 1e3)
    v_air = drive.air_fraction * (drive.atmospheric_pressure / p_abs) ** (
        1.0 / drive.polytropic_index)
    v_oil = 1.0 - drive.air_fraction
    return v_oil / (v_oil + v_air), v_air / (drive.polytropic_index * p_abs) / (v_oil + v_air)


def effective_bulk_modulus(drive: PlantParameters, pressure: float,
                           oil_bulk_modulus: float | None = None) -> float:
    """Return the effective bulk modulus [Pa] of `dynamics.bulk_modulus` at gauge `pressure`."""
    from dataclasses import replace

    from ..dynamics import bulk_modulus, constants

    oil = oil_bulk_modulus or drive.oil_bulk_modulus
    return float(bulk_modulus(float(pressure), constants(replace(drive, oil_bulk_modulus=oil))))


def land_coefficient(drive: PlantParameters) -> float:
    """Return k_v = rated flow / sqrt(rated drop per land) [m^3/(s*sqrt(Pa))] (`dynamics`)."""
    return drive.valve_rated_flow / math.sqrt(0.5 * drive.valve_rated_pressure_drop)


def _nominal_values(drive: PlantParameters) -> dict[str, float]:
    return {"inertia": drive.inertia, "gravity_moment": drive.gravity_moment,
            "coulomb_friction_positive": drive.coulomb_friction_positive,
            "coulomb_friction_negative": drive.coulomb_friction_negative,
            "static_friction": drive.static_friction, "viscous_friction": drive.viscous_friction,
            "valve_flow_coefficient": land_coefficient(drive),
            "compliance": 1.0 / drive.oil_bulk_modulus,
            "internal_leakage": drive.internal_leakage,
            "external_leakage": drive.external_leakage}


def _undetermined(names: list[str], reg: Regression) -> list[str]:
    return [k for k, v, c in zip(names, reg.theta, reg.ci95)
            if not math.isfinite(c) or c > NOT_EXCITED * abs(v) or (v < 0.0)]


MAX_FILLED_GAP = 5      # control periods: a gap up to this long is interpolated, a longer one cut


def segments(recordings: Sequence[JointRecording]) -> list[JointRecording]:
    """
    Return the recordings on an even time grid: short gaps filled, cut at long ones.

    Filtered differentiation needs evenly spaced samples, and a recorder under load loses some:
    a gap of up to `MAX_FILLED_GAP` periods is filled by linear interpolation, a longer one cuts
    the series (across it a derivative would be wrong).
    """
    out = []
    for rec in recordings:
        if len(rec.time) < 2:
            continue
        steps = np.diff(rec.time)
        dt = float(np.median(steps))
        cuts = np.flatnonzero(steps > (MAX_FILLED_GAP + 0.5) * dt) + 1
        for idx in np.split(np.arange(len(rec.time)), cuts):
            t = rec.time[idx]
            grid = t[0] + dt * np.arange(int(round((t[-1] - t[0]) / dt)) + 1)
            out.append(JointRecording(grid, *(np.interp(grid, t, getattr(rec, f)[idx])
                                              for f in RECORDED[1:])))
    return out


RECORDED = ("time", "angle", "speed", "pressure_a", "pressure_b", "spool", "valve_volts", "heel")


def _prepared(recordings: Sequence[JointRecording], drive: PlantParameters, joint: str,
              smoothing_window: float, decimate: int) -> tuple[_Smoothed, float, int]:
    """Return the usable smoothed samples of every recording, joined; the step and window."""
    parts, dt, window, total = [], None, 7, 0.0
    for rec in segments(recordings):
        if len(rec.time) < 3:
            continue
        dt = float(np.median(np.diff(rec.time)))
        window = _window(dt, smoothing_window)
        total += len(rec.time) * dt
        if len(rec.time) <= 2 * window:
            continue
        d = _smooth(rec, drive, dt, window, decimate)
        parts.append(_kept(d, _usable(d, drive)))
    used = sum(len(p["angle"]) for p in parts) * (dt or 0.0) * decimate
    if dt is None or used < MIN_DURATION:
        raise ExcitationError(f"{joint}: {used:.2f} s of the {total:.2f} s recorded are usable "
                              "(off the end stops, within the pressure range); identification "
                              f"needs at least {MIN_DURATION:g} s of motion")
    joined = {k: np.concatenate([p[k] for p in parts], axis=1 if k == "friction" else 0)
              for k in parts[0]}
    return _Smoothed(**joined), dt, window


def _fit_fixing(fit, essential: Sequence[str] = ()) -> tuple:
    """
    Fit, fix at nominal the worst undetermined parameter that is not `essential`, refit.

    `fit(fixed)` returns (Regression, free names, anything else); the last fit is returned.
    """
    fixed: set[str] = set()
    while True:
        reg, free, *extra = fit(fixed)
        bad = [k for k in _undetermined(free, reg) if k not in essential]
        if not bad:
            return reg, free, *extra

        def spread(k: str) -> float:
            i = free.index(k)
            return reg.ci95[i] / max(abs(reg.theta[i]), 1e-30)
        fixed.add(max(bad, key=spread))


def _refuse_unexcited(reg: Regression, free: list[str], essential: Sequence[str],
                      texts: Mapping[str, str], who: str, what: str) -> None:
    missing = [k for k in essential if k not in free or k in _undetermined(free, reg)]
    if missing:
        named = ", ".join(f"{k} ({texts[k]})" for k in missing)
        raise ExcitationError(
            f"{who}: the run does not excite the {what} enough to identify {named}; the "
            f"regressor's condition number is {reg.condition:.3g}. Record a move that swings "
            f"the {what} through tens of degrees with acceleration (a tack or a sine), not a hold")


KEPT = "not excited by this run: the nominal value is kept"


def _estimates(reg: Regression, free: list[str], names: Sequence[str], units: Sequence[str],
               nominal: Mapping[str, float], texts: Mapping[str, str],
               prefix: str = "") -> dict[str, Estimate]:
    """Return an Estimate per name: fitted when free, else the nominal value, not excited."""
    out = {}
    for k, unit in zip(names, units):
        key = prefix + k
        if key in free:
            i = free.index(key)
            out[k] = Estimate(float(reg.theta[i]), float(reg.ci95[i]), unit, texts[k])
        else:
            out[k] = Estimate(nominal[k], math.nan, unit, texts[k], excited=False, note=KEPT)
    return out


def _stribeck(ws: float, half: float, static_free: bool, drive: PlantParameters,
              text: str) -> Estimate:
    ok = static_free and math.isfinite(half) and half <= NOT_EXCITED * ws
    return Estimate(ws if ok else drive.stribeck_velocity, half if ok else math.nan, "rad/s",
                    text, excited=bool(ok), note="" if ok else KEPT)


def _chambers(d: _Smoothed, drive: PlantParameters, nominal: Mapping[str, float], max_lag: int,
              texts: Mapping[str, str]) -> tuple[dict[str, Estimate], dict]:
    """Return the chambers' estimates (valve, oil, leakages) and the fit's figures."""
    hreg, hfree = _fit_fixing(lambda fixed: _hydraulics_fit(d, drive, nominal, fixed, max_lag))
    names = ("valve_flow_coefficient", "compliance", "internal_leakage", "external_leakage")
    units = ("m^3/(s*sqrt(Pa))", "1/Pa", "m^3/(s*Pa)", "m^3/(s*Pa)")
    texts = {**texts, "compliance": texts["effective_bulk_modulus"]}
    est = _estimates(hreg, hfree, names, units, nominal, texts)
    comp = est.pop("compliance")
    mean_pressure = float(np.mean(np.concatenate([d.pressure_a, d.pressure_b])))
    est["oil_bulk_modulus"] = Estimate(
        1.0 / comp.value, comp.ci95 / comp.value ** 2, "Pa", comp.excitation, comp.excited,
        comp.note)
    beta = effective_bulk_modulus(drive, mean_pressure, 1.0 / comp.value)
    est["effective_bulk_modulus"] = Estimate(
        beta, beta * comp.ci95 / comp.value, "Pa",
        f"{comp.excitation}, at the mean {mean_pressure / 1e5:.0f} bar", comp.excited,
        comp.note)
    return est, {"hydraulics_residual_rms_m3_s": hreg.residual_rms,
                 "hydraulics_condition_number": hreg.condition,
                 "mean_chamber_pressure_Pa": mean_pressure}


def _not_excited_warnings(who: str, estimates: Mapping[str, Estimate]) -> list[str]:
    return [f"{who}: {k} not excited by this run ({e.excitation}): the nominal value is kept"
            for k, e in estimates.items() if not e.excited]


def identify_joint(recordings: JointRecording | Sequence[JointRecording], drive: PlantParameters,
                   joint: str = "keel_cant", smoothing_window: float = 0.101,
                   decimate: int = 5) -> JointIdentification:
    """
    Identify one keel joint from its recordings (one run or several); `drive` gives the geometry.

    Refuses (ExcitationError) runs too short or that leave the gravity moment or the inertia
    undetermined; parameters the runs did not excite keep the nominal value, with a warning.
    """
    if isinstance(recordings, JointRecording):
        recordings = [recordings]
    d, dt, window = _prepared(recordings, drive, joint, smoothing_window, decimate)
    texts = _excitation_texts(d, drive)
    nominal = _nominal_values(drive)
    max_lag = max(4, 4 * window // decimate)

    # the rigid body: fix what the run leaves undetermined, refit; refuse without J and m g l
    reg, free, ws, ws_half = _fit_fixing(
        lambda fixed: _mechanics_fit(d, drive, nominal, fixed, max_lag), ESSENTIAL)
    _refuse_unexcited(reg, free, ESSENTIAL, texts, joint, "keel")
    estimates = _estimates(reg, free, MECHANICS, MECHANICS_UNITS, nominal, texts)
    estimates["stribeck_velocity"] = _stribeck(ws, ws_half, "static_friction" in free, drive,
                                               texts["stribeck_velocity"])
    chambers, hyd_fit = _chambers(d, drive, nominal, max_lag, texts)
    estimates.update(chambers)
    fit = {"mechanics_residual_rms_Nm": reg.residual_rms,
           "mechanics_condition_number": reg.condition, **hyd_fit,
           "derivative_window_s": window * dt}
    warnings = _not_excited_warnings(joint, estimates)
    values = _schema_values(estimates, drive, warnings, joint)
    return JointIdentification(joint=joint, estimates=estimates, values=values,
                               warnings=warnings, samples=len(d.angle), fit=fit)


def _schema_values(est: Mapping[str, Estimate], drive: PlantParameters, warnings: list[str],
                   joint: str) -> dict[str, float]:
    """Return the identified estimates as parameter-set keys, clipped into the schema's ranges."""
    out = {k: est[k].value for k in ("coulomb_friction_positive",
                                     "coulomb_friction_negative", "static_friction",
                                     "viscous_friction", "stribeck_velocity",
                                     "internal_leakage", "external_leakage",
                                     "oil_bulk_modulus")}
    if "inertia" in est:                       # the keel; a crane joint's are its arm's masses
        out["inertia"] = est["inertia"].value
        out["keel_mass"] = est["gravity_moment"].value / (drive.gravity * drive.cg_distance)
    out["valve_rated_flow"] = (est["valve_flow_coefficient"].value
                               * math.sqrt(0.5 * drive.valve_rated_pressure_drop))
    peak = max(out["coulomb_friction_positive"], out["coulomb_friction_negative"])
    if out["static_friction"] < peak:
        warnings.append(f"{joint}: the fitted static friction {out['static_friction']:.0f} N*m is "
                        f"below a Coulomb level: set to {peak:.0f} N*m (no Stribeck peak)")
        out["static_friction"] = peak
    for k, v in list(out.items()):
        spec = SCHEMA[k]
        clipped = min(max(v, spec.low), spec.high)
        if clipped != v:
            warnings.append(f"{joint}: {k} = {v:g} {spec.unit} is outside the schema's range: "
                            f"{clipped:g} {spec.unit} is written")
            out[k] = clipped
    return out
