"""
Inner loop: a motor-torque demand [N*m] to a valve voltage [V] (DESIGN.md §4).

The load pressure wanted is ``p_L,des = tau_des / D_m``. A first-order load-pressure
loop with the motor flow fed forward asks for the load flow

    Q_L,des = D_m omega + C_l p_L + (omega_p / k_h) (p_L,des - p_L + omega_i int(p_L,des - p_L))

(so that ``p_L_dot = omega_p (p_L,des - p_L)`` in the bilinear model), and the bilinear
flow term is inverted with the measured load pressure. The integral term (corner
``omega_i`` = `pressure_integral_bandwidth`, 0 for none) removes the static error the
leakage and null-flow model leaves: without it the drive delivers a torque a few hundred
N*m off the demand at rest, which a law fed the *measured* torque (NEC) never integrates
out. It is not integrated while the command is cut (clamping anti-windup).

    u = Q_L,des / (k_q - k_qp sign(Q_L,des) p_L)

The torque demand is limited to what the supply can give, the voltage to the valve
input range; the observers take the *measured* torque, so saturation winds nothing up.
"""
from __future__ import annotations

from dataclasses import dataclass

from hydro_plant.bilinear import (load_pressure_gain, null_flow_pressure_coefficient,
                                  valve_coefficients)
from hydro_plant.parameters import PlantParameters


@dataclass
class TorqueCommand:
    volts: float              # valve input [V]
    torque_demand: float      # after the torque limit [N*m]
    saturated: bool           # torque or voltage limit active


class TorqueLoop:
    def __init__(self, nominal: PlantParameters, pressure_bandwidth: float = 150.0,
                 working_load_pressure: float | None = None, torque_margin: float = 0.9,
                 pressure_integral_bandwidth: float = 0.0, control_period: float = 1e-3) -> None:
        if not pressure_bandwidth > 0:
            raise ValueError(f"pressure_bandwidth must be > 0 rad/s, got {pressure_bandwidth}")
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
        self.torque_limit = torque_margin * p.displacement * (p.supply_pressure - p.tank_pressure)
        self.volt_limit = p.input_voltage_limit
        self.pressure_integral_bandwidth = pressure_integral_bandwidth
        self.control_period = control_period
        self.pressure_error_integral = 0.0      # int(p_L,des - p_L) dt [Pa*s]

    def command(self, torque_demand: float, speed: float, load_pressure: float) -> TorqueCommand:
        """Return the valve voltage for a torque demand, given speed [rad/s] and p_L [Pa]."""
        tau = min(max(torque_demand, -self.torque_limit), self.torque_limit)
        saturated = tau != torque_demand
        p_des = tau / self.displacement
        q_des = (self.displacement * speed + self.leak * load_pressure
                 + self.pressure_bandwidth / self.k_h
                 * (p_des - load_pressure
                    + self.pressure_integral_bandwidth * self.pressure_error_integral))
        sign = 1.0 if q_des >= 0.0 else -1.0
        # never invert through zero
        gain = max(self.k_q - self.k_qp * sign * load_pressure, 0.1 * self.k_q)
        volts = q_des / gain
        if abs(volts) > self.volt_limit:
            volts, saturated = sign * self.volt_limit, True
        if not saturated and self.pressure_integral_bandwidth > 0.0:
            self.pressure_error_integral += (p_des - load_pressure) * self.control_period
        return TorqueCommand(volts=volts, torque_demand=tau, saturated=saturated)
