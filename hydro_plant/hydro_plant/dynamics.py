"""
Right-hand side of the truth plant (docs/DESIGN.md §1, paper eq. 55-58), compiled with numba.

State ``x = [q, omega, p_A, p_B, s, s_dot]`` (rad, rad/s, Pa gauge, Pa gauge, spool travel
-1..1, 1/s); input ``u`` the valve voltage [V]. The environment is the heel angle
``phi(t) = mean + amplitude * sin(2 pi t / period + phase) + roll * sin(2 pi t / roll_period)``
(the sailing heel and the wave roll), a list of impacts, each a torque pulse
``(start [s], torque [N*m], duration [s], rise [s])`` with raised-cosine edges, and the sea
(`sea_torque`, docs/sea.md): the fin's and bulb's lift, the wave forces, the roll's inertia.

Everything here is a pure function of its arguments so that the offline simulation,
the ROS plant node and the vectorised sweep run the same arithmetic.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .parameters import PlantParameters

STATE_FIELDS = ("angle", "speed", "pressure_a", "pressure_b", "spool", "spool_speed")
STATE_UNITS = ("rad", "rad/s", "Pa", "Pa", "1", "1/s")
Q, W, PA, PB, S, SD = range(6)


class PlantConstants(NamedTuple):
    """Parameters in the form the kernel uses (derived coefficients precomputed)."""

    inertia: float
    gravity_moment: float          # m g l [N*m]
    cant_limit: float
    stop_k: float
    stop_c: float
    coulomb_pos: float
    coulomb_neg: float
    static: float
    stribeck_w: float
    viscous: float
    smooth_w: float
    hydro_c: float
    disp: float
    va0: float
    vb0: float
    v_min: float                   # floor on chamber volume [m^3] (never reached in use)
    beta_oil: float
    air_fraction: float
    poly_inv: float                # 1/n
    poly_n: float
    p_atm: float
    c_int: float
    c_ext: float
    p_supply: float
    p_tank: float
    p_relief: float
    g_relief: float                # relief conductance above cracking [m^3/(s*Pa)]
    g_makeup: float
    k_valve: float                 # C_d w sqrt(2/rho) per land at full opening [m^3/(s*sqrt(Pa))]
    underlap: float
    p_laminar: float
    wv: float
    zv: float
    k_u: float
    u_max: float


def constants(p: PlantParameters) -> PlantConstants:
    """Derive the kernel constants from a validated parameter set."""
    per_land_drop = 0.5 * p.valve_rated_pressure_drop
    v_min = 1e-3 * min(p.chamber_volume_a, p.chamber_volume_b)
    return PlantConstants(
        inertia=p.inertia, gravity_moment=p.gravity_moment, cant_limit=p.cant_limit,
        stop_k=p.end_stop_stiffness, stop_c=p.end_stop_damping,
        coulomb_pos=p.coulomb_friction_positive, coulomb_neg=p.coulomb_friction_negative,
        static=p.static_friction, stribeck_w=p.stribeck_velocity, viscous=p.viscous_friction,
        smooth_w=p.friction_smoothing_velocity, hydro_c=p.hydro_damping,
        disp=p.displacement, va0=p.chamber_volume_a, vb0=p.chamber_volume_b, v_min=v_min,
        beta_oil=p.oil_bulk_modulus, air_fraction=p.air_fraction,
        poly_inv=1.0 / p.polytropic_index, poly_n=p.polytropic_index, p_atm=p.atmospheric_pressure,
        c_int=p.internal_leakage, c_ext=p.external_leakage,
        p_supply=p.supply_pressure, p_tank=p.tank_pressure, p_relief=p.relief_pressure,
        g_relief=p.relief_full_flow / p.relief_override, g_makeup=p.makeup_conductance,
        k_valve=p.valve_rated_flow / math.sqrt(per_land_drop),
        underlap=p.valve_underlap, p_laminar=p.valve_laminar_pressure,
        wv=p.spool_natural_frequency, zv=p.spool_damping_ratio, k_u=p.spool_gain,
        u_max=p.input_voltage_limit)


def environment(heel_mean: float = 0.0, heel_amplitude: float = 0.0, heel_period: float = 8.0,
                impacts: list[tuple[float, float, float, float]] | None = None,
                heel_phase: float = 0.0, roll_amplitude: float = 0.0, roll_period: float = 8.0
                ) -> tuple[np.ndarray, np.ndarray]:
    """
    Pack the heel and the impacts ``(start s, torque N*m, duration s, rise s)``.

    The heel: the sailing heel (mean rad, amplitude rad, period s, phase rad) and the wave
    roll (amplitude rad, period s) that adds to it.
    """
    heel = np.array([heel_mean, heel_amplitude, heel_period, heel_phase, roll_amplitude,
                     roll_period], dtype=np.float64)
    imp = np.zeros((0, 4)) if not impacts else np.asarray(impacts, dtype=np.float64).reshape(-1, 4)
    return heel, np.ascontiguousarray(imp)


@njit(cache=True)
def sailing_heel(t: float, heel: np.ndarray) -> float:
    """Return the sailing heel, the `heel` section's mean + sine [rad]; its sign is the tack."""
    return heel[0] + heel[1] * math.sin(2.0 * math.pi * t / heel[2] + heel[3])


@njit(cache=True)
def heel_angle(t: float, heel: np.ndarray) -> float:
    """Heel angle of the boat phi(t) [rad]: the sailing heel plus the wave roll (`sea.roll`)."""
    phi = sailing_heel(t, heel)
    if heel[4] != 0.0:
        phi += heel[4] * math.sin(2.0 * math.pi * t / heel[5])
    return phi


@njit(cache=True)
def heel_rate(t: float, heel: np.ndarray) -> float:
    """Return d phi / dt [rad/s]."""
    w_s, w_r = 2.0 * math.pi / heel[2], 2.0 * math.pi / heel[5]
    return heel[1] * w_s * math.cos(w_s * t + heel[3]) + heel[4] * w_r * math.cos(w_r * t)


@njit(cache=True)
def heel_acceleration(t: float, heel: np.ndarray) -> float:
    """Return d^2 phi / dt^2 [rad/s^2]."""
    w_s, w_r = 2.0 * math.pi / heel[2], 2.0 * math.pi / heel[5]
    return -(heel[1] * w_s * w_s * math.sin(w_s * t + heel[3])
             + heel[4] * w_r * w_r * math.sin(w_r * t))


# The packed sea (hydro_plant.sea.pack): row 0 the scalars at these columns, then one row per
# wave component at the WAVE_* columns. No rows: no sea (the plant of a scenario without `sea:`).
SEA_COLUMNS = 10
(SEA_SPEED, SEA_LEEWAY, SEA_LEEWAY_HEEL, SEA_FIN_LIFT, SEA_FIN_ARM, SEA_BULB_LIFT, SEA_BULB_ARM,
 SEA_BULB_INERTIA, SEA_PIVOT_DEPTH) = range(9)
WAVE_AMPLITUDE, WAVE_LATERAL, WAVE_FREQUENCY, WAVE_NUMBER, WAVE_ENCOUNTER, WAVE_PHASE = range(6)


@njit(cache=True)
def no_sea() -> np.ndarray:
    """Return the packed sea of a scenario without `sea:` (no rows)."""
    return np.zeros((0, SEA_COLUMNS))


@njit(cache=True)
def wave_kinematics(t: float, z_fin: float, z_bulb: float, sea: np.ndarray) -> tuple:
    """
    Return the waves' lateral orbital velocity at the fin and the bulb, and acceleration there.

    Linear (Airy) deep-water waves, a sum over the packed components: velocity
    ``sum a_i w_i sin(beta) e^(-k_i z) cos(w_e,i t + eps_i)`` [m/s] at depth z [m] below the
    still waterline, acceleration ``-sum a_i w_i^2 sin(beta) e^(-k_i z) sin(...)`` [m/s^2]
    (its time derivative in the earth frame, at the boat's place).
    """
    v_fin, v_bulb, a_bulb = 0.0, 0.0, 0.0
    for i in range(1, sea.shape[0]):
        lateral, w, k = sea[i, WAVE_LATERAL], sea[i, WAVE_FREQUENCY], sea[i, WAVE_NUMBER]
        phase = sea[i, WAVE_ENCOUNTER] * t + sea[i, WAVE_PHASE]
        c, s = math.cos(phase), math.sin(phase)
        fin = lateral * w * math.exp(-k * z_fin)
        bulb = lateral * w * math.exp(-k * z_bulb)
        v_fin += fin * c
        v_bulb += bulb * c
        a_bulb -= bulb * w * s
    return v_fin, v_bulb, a_bulb


@njit(cache=True)
def sea_torque(q: float, w: float, t: float, inertia: float, heel: np.ndarray,
               sea: np.ndarray) -> float:
    """
    Return the sea's torque on the keel about the cant pivot [N*m] (docs/sea.md); 0 without sea.

    With theta = q - phi the keel's angle from the true vertical and U the boat speed:
    the lift of fin and bulb, ``K_p U ((U lambda + v_p) cos(theta) - r_p theta_dot)`` each
    (K_p = rho A_p a_p r_p / 2; leeway lambda toward windward, following the tack as
    tanh(sailing heel / leeway_heel); v_p the waves' lateral velocity at its depth), the
    bulb's wave inertia force ``rho V_b (1 + C_a) a_b r_b cos(theta)`` and the hull's roll,
    ``J phi_ddot``: q is measured from the hull, whose roll turns the keel's frame.
    """
    if sea.shape[0] == 0:
        return 0.0
    h = sea[0]
    phi = heel_angle(t, heel)
    cos_theta = math.cos(q - phi)
    theta_dot = w - heel_rate(t, heel)
    speed = h[SEA_SPEED]
    leeway = h[SEA_LEEWAY] * math.tanh(sailing_heel(t, heel) / h[SEA_LEEWAY_HEEL])
    r_fin, r_bulb = h[SEA_FIN_ARM], h[SEA_BULB_ARM]
    z_fin = max(h[SEA_PIVOT_DEPTH] + r_fin * cos_theta, 0.0)
    z_bulb = max(h[SEA_PIVOT_DEPTH] + r_bulb * cos_theta, 0.0)
    v_fin, v_bulb, a_bulb = wave_kinematics(t, z_fin, z_bulb, sea)
    fin = h[SEA_FIN_LIFT] * speed * ((speed * leeway + v_fin) * cos_theta - r_fin * theta_dot)
    bulb = h[SEA_BULB_LIFT] * speed * ((speed * leeway + v_bulb) * cos_theta - r_bulb * theta_dot)
    return fin + bulb + h[SEA_BULB_INERTIA] * a_bulb * cos_theta + inertia * heel_acceleration(
        t, heel)


@njit(cache=True)
def external_torque(t: float, impacts: np.ndarray) -> float:
    """Sum of impact torques T_ext(t) [N*m]: flat-topped pulses with raised-cosine edges."""
    total = 0.0
    for i in range(impacts.shape[0]):
        t0, torque, duration, rise = impacts[i, 0], impacts[i, 1], impacts[i, 2], impacts[i, 3]
        tau = t - t0
        if tau <= 0.0 or tau >= duration:
            continue
        env = 1.0
        if rise > 0.0:
            if tau < rise:
                env = 0.5 - 0.5 * math.cos(math.pi * tau / rise)
            elif tau > duration - rise:
                env = 0.5 - 0.5 * math.cos(math.pi * (duration - tau) / rise)
        total += torque * env
    return total


@njit(cache=True)
def bulk_modulus(p: float, c: PlantConstants) -> float:
    """Effective bulk modulus of oil with entrained air at gauge pressure p [Pa]."""
    p_abs = max(p + c.p_atm, 1e3)
    v_air = c.air_fraction * (c.p_atm / p_abs) ** c.poly_inv
    v_oil = 1.0 - c.air_fraction
    return (v_oil + v_air) / (v_oil / c.beta_oil + v_air / (c.poly_n * p_abs))


@njit(cache=True)
def orifice(dp: float, c: PlantConstants) -> float:
    """sqrt(|dp|)*sign(dp), made smooth (laminar) for |dp| << p_laminar [sqrt(Pa)]."""
    return dp / (dp * dp + c.p_laminar * c.p_laminar) ** 0.25


@njit(cache=True)
def friction_torque(w: float, c: PlantConstants) -> float:
    """Armstrong friction: Coulomb (per direction) + Stribeck peak + viscous, smooth at 0 [N*m]."""
    sgn = math.tanh(w / c.smooth_w)
    coulomb = 0.5 * (c.coulomb_pos + c.coulomb_neg) + 0.5 * (c.coulomb_pos - c.coulomb_neg) * sgn
    r = w / c.stribeck_w
    return (coulomb + (c.static - coulomb) * math.exp(-r * r)) * sgn + c.viscous * w


STOP_DAMPING_DEPTH = 1e-4  # rad: contact damping ramps in over this penetration


@njit(cache=True)
def end_stop_torque(q: float, w: float, c: PlantConstants) -> float:
    """
    Stiff damped contact at +/-cant_limit; pushes only, never pulls [N*m].

    The damping ramps in with penetration (Hunt-Crossley-like) so that the contact
    force is continuous at first touch instead of jumping to c*omega.
    """
    if q > c.cant_limit:
        depth = q - c.cant_limit
        return -max(0.0, c.stop_k * depth + c.stop_c * min(1.0, depth / STOP_DAMPING_DEPTH) * w)
    if q < -c.cant_limit:
        depth = -c.cant_limit - q
        return max(0.0, c.stop_k * depth - c.stop_c * min(1.0, depth / STOP_DAMPING_DEPTH) * w)
    return 0.0


@njit(cache=True)
def flows(x: np.ndarray, c: PlantConstants) -> tuple:
    """
    Valve land, relief, make-up and leakage flows [m^3/s] at state x.

    Returns (Q_PA, Q_AT, Q_PB, Q_BT, Q_relief_A, Q_relief_B, Q_makeup_A, Q_makeup_B,
    Q_internal A->B, Q_external_A, Q_external_B). Underlapped four-land valve: at spool
    s the P->A and B->T lands are open by (underlap + s), P->B and A->T by (underlap - s).
    """
    pa, pb, s = x[PA], x[PB], x[S]
    s = min(max(s, -1.0), 1.0)
    ul = c.underlap
    open_pos = max(ul + s, 0.0)
    open_neg = max(ul - s, 0.0)
    q_pa = c.k_valve * open_pos * orifice(c.p_supply - pa, c)
    q_at = c.k_valve * open_neg * orifice(pa - c.p_tank, c)
    q_pb = c.k_valve * open_neg * orifice(c.p_supply - pb, c)
    q_bt = c.k_valve * open_pos * orifice(pb - c.p_tank, c)
    q_rva = c.g_relief * max(pa - c.p_relief, 0.0)
    q_rvb = c.g_relief * max(pb - c.p_relief, 0.0)
    q_mka = c.g_makeup * max(c.p_tank - pa, 0.0)
    q_mkb = c.g_makeup * max(c.p_tank - pb, 0.0)
    q_int = c.c_int * (pa - pb)
    return (q_pa, q_at, q_pb, q_bt, q_rva, q_rvb, q_mka, q_mkb, q_int, c.c_ext * pa, c.c_ext * pb)


@njit(cache=True)
def drive_rhs(x: np.ndarray, u: float, c: PlantConstants, dx: np.ndarray) -> tuple:
    """
    Return the drive's part of dx/dt (chambers, spool, dq/dt), written into dx.

    dx[W] is left to the mechanics. Returns (motor torque D_m p_L, friction torque, end-stop
    torque) [N*m].
    """
    q, w, pa, pb, s, sd = x[Q], x[W], x[PA], x[PB], x[S], x[SD]
    q_pa, q_at, q_pb, q_bt, q_rva, q_rvb, q_mka, q_mkb, q_int, q_ea, q_eb = flows(x, c)
    va = max(c.va0 + c.disp * q, c.v_min)
    vb = max(c.vb0 - c.disp * q, c.v_min)
    dx[Q] = w
    dx[PA] = bulk_modulus(pa, c) / va * (q_pa - q_at - c.disp * w - q_int - q_ea - q_rva + q_mka)
    dx[PB] = bulk_modulus(pb, c) / vb * (q_pb - q_bt + c.disp * w + q_int - q_eb - q_rvb + q_mkb)
    u_sat = min(max(u, -c.u_max), c.u_max)
    dx[S] = sd
    dx[SD] = c.wv * c.wv * (c.k_u * u_sat - s) - 2.0 * c.zv * c.wv * sd
    return c.disp * (pa - pb), friction_torque(w, c), end_stop_torque(q, w, c)


@njit(cache=True)
def keel_acceleration(q: float, w: float, t: float, torque: float, friction: float, stop: float,
                      c: PlantConstants, heel: np.ndarray, impacts: np.ndarray,
                      sea: np.ndarray) -> float:
    """
    Return the keel's mechanics (eq. 55, with the sea of docs/sea.md).

    J q_ddot = tau - T_fric - m g l sin(q - phi) - c_h w|w| + T_ext + T_stop + T_sea.
    """
    gravity = c.gravity_moment * math.sin(q - heel_angle(t, heel))
    load = friction + gravity + c.hydro_c * w * abs(w) - external_torque(t, impacts) - stop
    if sea.shape[0] > 0:
        load -= sea_torque(q, w, t, c.inertia, heel, sea)
    return (torque - load) / c.inertia


@njit(cache=True)
def rhs(x: np.ndarray, u: float, t: float, c: PlantConstants, heel: np.ndarray,
        impacts: np.ndarray, sea: np.ndarray, dx: np.ndarray) -> None:
    """dx/dt of the one-joint keel plant into dx (eq. 55-58, as docs/DESIGN.md §1 reads them)."""
    torque, friction, stop = drive_rhs(x, u, c, dx)
    dx[W] = keel_acceleration(x[Q], x[W], t, torque, friction, stop, c, heel, impacts, sea)


@njit(cache=True)
def limit_spool(x: np.ndarray) -> None:
    """Spool travel stop: position held in [-1, 1], speed into the stop removed."""
    if x[S] > 1.0:
        x[S] = 1.0
        x[SD] = min(x[SD], 0.0)
    elif x[S] < -1.0:
        x[S] = -1.0
        x[SD] = max(x[SD], 0.0)


def stiffness_bound(c: PlantConstants) -> float:
    """
    Upper estimate of the fastest eigenvalue magnitude of the plant [1/s].

    Pressure modes: beta/V times each flow-pressure coefficient, with beta where that
    path acts (valve lands and relief up to the relief pressure, the make-up valve at
    tank pressure, where entrained air makes the oil soft); spool modes: omega_v;
    end-stop contact: sqrt(k/J) and c/J.
    """
    v_min = min(c.va0, c.vb0) - c.disp * c.cant_limit * 1.05
    laminar_slope = c.k_valve * (1.0 + c.underlap) / math.sqrt(c.p_laminar)
    beta_high = bulk_modulus(c.p_relief, c)
    pressure = max(beta_high * (max(laminar_slope, c.g_relief) + c.c_int + c.c_ext),
                   bulk_modulus(c.p_tank, c) * c.g_makeup) / v_min
    hydraulic = math.sqrt(beta_high * c.disp ** 2 * 2.0 / v_min / c.inertia)
    stop = max(math.sqrt(c.stop_k / c.inertia), c.stop_c / c.inertia)
    return max(pressure, c.wv * (1.0 + c.zv), hydraulic, stop)


def substeps_for(c: PlantConstants, control_period: float, step_factor: float = 0.35) -> int:
    """
    Count the sub-steps per control period so that |lambda_max| h <= step_factor.

    That keeps RK4 stable and accurate.
    """
    return max(1, math.ceil(control_period * stiffness_bound(c) / step_factor))


def power_terms(x: np.ndarray, u: float, t: float, c: PlantConstants, heel: np.ndarray,
                impacts: np.ndarray, sea: np.ndarray | None = None) -> dict[str, float]:
    """
    Instantaneous powers [W] for an energy audit of the plant.

    ``port`` is the hydraulic power the valve delivers at the motor ports
    (p_A Q_A + p_B Q_B_in); it goes into ``motor`` (D_m p_L omega), ``leakage``,
    ``relief`` (minus what the make-up valves bring, ``makeup``) and ``compression``
    (p V / beta * dp/dt, energy stored in the oil). The motor power goes into
    ``friction``, ``hydro_damping``, the end stops (``end_stop``, elastic and damping),
    kinetic and potential energy, with ``external`` the impacts' power into the keel (and
    ``sea`` the sea's, `sea_torque`).
    """
    sea = no_sea() if sea is None else sea
    dx = np.empty(6)
    rhs(x, u, t, c, heel, impacts, sea, dx)
    q, w, pa, pb = x[Q], x[W], x[PA], x[PB]
    q_pa, q_at, q_pb, q_bt, q_rva, q_rvb, q_mka, q_mkb, q_int, q_ea, q_eb = flows(x, c)
    va, vb = c.va0 + c.disp * q, c.vb0 - c.disp * q
    return {
        "port": pa * (q_pa - q_at) + pb * (q_pb - q_bt),
        "motor": c.disp * (pa - pb) * w,
        "leakage": q_int * (pa - pb) + q_ea * pa + q_eb * pb,
        "relief": q_rva * pa + q_rvb * pb,
        "makeup": q_mka * pa + q_mkb * pb,
        "compression": pa * va / bulk_modulus(pa, c) * dx[PA] + pb * vb / bulk_modulus(pb, c)
        * dx[PB],
        "friction": friction_torque(w, c) * w,
        "hydro_damping": c.hydro_c * w * w * abs(w),
        "end_stop": -end_stop_torque(q, w, c) * w,
        "external": external_torque(t, impacts) * w,
        "sea": sea_torque(q, w, t, c.inertia, heel, sea) * w,
    }


def mechanical_energy(x: np.ndarray, c: PlantConstants, heel_angle_rad: float) -> float:
    """Kinetic plus gravitational potential energy of the keel [J] (heel held constant)."""
    return 0.5 * c.inertia * x[W] ** 2 + c.gravity_moment * (1.0 - math.cos(x[Q] - heel_angle_rad))
