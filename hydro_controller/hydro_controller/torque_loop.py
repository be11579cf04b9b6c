"""
Inner loop: a motor-torque demand [N*m] to a valve voltage [V] (docs/DESIGN.md §4).

The load pressure wanted is ``p_L,des = tau_des / D_m``. A first-order load-pressure
loop with the motor flow fed forward asks for the load flow

    Q_L,des = D_m omega + C_l p_L + (omega_p / k_h) (p_L,des - p_L + omega_i int(p_L,des - p_L))

(so that ``p_L_dot = omega_p (p_L,des - p_L)`` in the bilinear model), and the bilinear
flow term is inverted with the measured load pressure:

    u = Q_L,des / (k_q - k_qp sign(Q_L,des) p_L)

The integral term (corner ``omega_i`` = `pressure_integral_bandwidth`, 0 for none, the
default) removes the static error the leakage and null-flow model leaves: without it the
drive delivers a torque a few hundred N*m off the demand at rest, which a law fed the
*measured* torque (NEC) never integrates out. It is not integrated while the command is
cut (clamping anti-windup).

`rate_feedforward` (a share r, 0 by default) adds ``r p_L,des_dot / k_h`` to the flow asked
(the filtered demand's change over one period), so that ``p_L_dot = omega_p (p_L,des - p_L)
+ r p_L,des_dot``: at r = 1 the loop's first-order lag is taken out. Measured on `nominal`
(`hydro sim`, omega_c 6 rad/s): NEC 0.0237 -> 0.0216 mrad, computed torque + integral
0.0206 -> 0.0186, ARC 0.0198 -> 0.0188, but the valve's chatter doubles (0.046 -> 0.113 V
for NEC, 0.11-0.13 V for the others, over the 0.1 V every law is held to): it differences
the demand, and the demand carries the sensors' noise. At r = 0.5 chatter is 0.056-0.071 V
for a 3-6 % smaller error. Every law may use it; `hydro design` does not search it.

The torque demand is first filtered by the ramp-invariant second-order low-pass

    F(s) = (1 + 2 s / omega_f) / (1 + s / omega_f)^2,   omega_f = torque_filter_bandwidth

(two first-order stages x1, x2, each discretised exactly at the control period T with the
gain ``1 - e^{-omega_f T}``, output ``2 x1 - x2``; started at the first demand). Every law's
demand carries the speed sensor's noise times its derivative gain (NEC through n_hat,
whose observer is fed the measured speed; exact linearisation through 2 omega_c M and the
friction model's slope at rest); unfiltered that reaches the valve as ~0.3 V RMS step to
step on `nominal`. F rolls off as 2 omega_f / s above omega_f, yet follows a ramp with no
lag (the two stages' lags cancel in 2 x1 - x2), so the smooth part of the demand (gravity,
q_ddot_d) is not delayed; its gain peaks at 1.12 (+1 dB) near omega_f. A plain first-order
filter with the same noise cut lags the demand and doubled NEC's error during the move
(measured: first order at 100 rad/s, 0.37 mrad against 0.29 mrad RMS over 2-8.5 s).
0 turns it off.

The torque demand is then limited to what valve authority gives (`torque_cap`): at full
spool the orifice law passes ``Q = K sqrt((p_S - p_T - p_L) / 2)`` (K = rated flow /
sqrt(rated drop / 2)), so a drive that must also pass the flow ``D_m |omega| + C_l (p_S -
p_T)`` can hold at most ``p_L = p_S - p_T - 2 (Q / K)^2`` while the torque drives the motion;
holding or braking (torque against the speed) it can hold the whole span ``p_S - p_T``. Of
that, `torque_margin` (0.97) is used, the rest left for the pressure loop to regulate with
(the cap was a fixed 0.9 D_m (p_S - p_T), which left 10 % of the stall torque unused). The
voltage is limited to the valve input range; the observers take the *measured* torque, so
saturation winds nothing up.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydro_plant.bilinear import (load_pressure_gain, null_flow_pressure_coefficient,
                                  valve_coefficients)
from hydro_plant.parameters import PlantParameters

from .control_step import TORQUE_LOOP_COLUMNS, demand_filter, torque_cap, torque_loop_step


@dataclass
class TorqueCommand:
    volts: float              # valve input [V]
    torque_demand: float      # after the torque limit [N*m]
    saturated: bool           # torque or voltage limit active


class TorqueLoop:
    def __init__(self, nominal: PlantParameters, pressure_bandwidth: float = 150.0,
                 working_load_pressure: float | None = None, torque_margin: float = 0.97,
                 demand_filter_bandwidth: float = 0.0, control_period: float = 1e-3,
                 pressure_integral_bandwidth: float = 0.0,
                 rate_feedforward: float = 0.0) -> None:
        if not pressure_bandwidth > 0:
            raise ValueError(f"pressure_bandwidth must be > 0 rad/s, got {pressure_bandwidth}")
        if not demand_filter_bandwidth >= 0:
            raise ValueError(f"torque_filter_bandwidth must be >= 0 rad/s (0: off), got "
                             f"{demand_filter_bandwidth}")
        if not pressure_integral_bandwidth >= 0:
            raise ValueError(f"pressure_integral_bandwidth must be >= 0 rad/s, got "
                             f"{pressure_integral_bandwidth}")
        p = nominal
        if working_load_pressure is None:
            working_load_pressure = (p.supply_pressure - p.tank_pressure) / 3.0
        self.displacement = p.displacement
        self.k_h = load_pressure_gain(p)
        self.k_q, self.k_qp = valve_coefficients(p, working_load_pressure)
        self.leak = (p.internal_leakage + 0.5 * p.external_leakage
                     + null_flow_pressure_coefficient(p))
        self.pressure_bandwidth = pressure_bandwidth
        # valve authority (torque_cap): span [Pa], 2 / K^2 [Pa s^2/m^6], leakage flow [m^3/s]
        self.pressure_span = p.supply_pressure - p.tank_pressure
        full_spool = p.valve_rated_flow / math.sqrt(0.5 * p.valve_rated_pressure_drop)   # K
        self.authority = 2.0 / full_spool ** 2
        self.leak_flow = (p.internal_leakage + 0.5 * p.external_leakage) * self.pressure_span
        self.torque_margin = torque_margin
        # holding or braking: the whole span, less what the leakage flow costs [N*m]
        self.torque_limit = torque_margin * p.displacement * (
            self.pressure_span - self.authority * self.leak_flow ** 2)
        self.volt_limit = p.input_voltage_limit
        self.pressure_integral_bandwidth = pressure_integral_bandwidth
        self.rate_feedforward = rate_feedforward
        self.control_period = control_period
        # the demand filter's gain per step (1: no filter)
        self.filter_gain = (1.0 - math.exp(-demand_filter_bandwidth * control_period)
                            if demand_filter_bandwidth > 0 else 1.0)
        # (x1, x2) of the demand filter [N*m] (NaN before the first demand), int(p_L,des - p_L)
        # dt [Pa*s]: the state `control_step.torque_loop_step` advances
        self.state = np.array([math.nan, math.nan, 0.0])

    @property
    def columns(self) -> np.ndarray:
        """Return the loop's design as `control_step.TORQUE_LOOP_COLUMNS`."""
        return np.array([getattr(self, name) for name in TORQUE_LOOP_COLUMNS])

    def filtered(self, torque_demand: float) -> float:
        """Return the demand through F(s) (one control period on), updating its two stages."""
        return demand_filter(self.state, self.filter_gain, float(torque_demand))

    def torque_cap(self, torque: float, speed: float) -> float:
        """Return the largest |torque| [N*m] the valve gives a demand of this sign at a speed."""
        return torque_cap(self.columns, float(torque), float(speed))

    def get_state(self) -> tuple[float, float, float]:
        """Return the filter's two stages (NaN before the first demand), the pressure integral."""
        x1, x2, integral = (float(v) for v in self.state)
        return x1, x2, integral

    def set_state(self, state: tuple[float, float, float]) -> None:
        """Continue from `get_state()` (a redesigned loop keeps its filter and integral)."""
        self.state = np.array([float(v) for v in state])

    def command(self, torque_demand: float, speed: float, load_pressure: float) -> TorqueCommand:
        """Return the valve voltage for a torque demand, given speed [rad/s] and p_L [Pa]."""
        volts, tau, cut = torque_loop_step(self.columns, self.state, float(torque_demand),
                                           float(speed), float(load_pressure))
        return TorqueCommand(volts=volts, torque_demand=tau, saturated=cut)
