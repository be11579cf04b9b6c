"""
Linear active disturbance rejection control, ADRC (Gao 2003; Han 2009).

Per joint, ``q_ddot = f + b0 u`` with ``b0 = 1/M0`` (M0 as NEC's, eq. 22-24) and the *total
disturbance* f (gravity, friction, heel, coupling, mismatch). A linear extended state
observer (LESO) on ``y = q`` estimates ``[q, q_dot, f]``; Gao's bandwidth parametrisation
puts its three poles at -omega_o (``beta = [3 omega_o, 3 omega_o^2, omega_o^3]``), and the
law ``u = (q_ddot_d + k_p (q_d - q_hat) + k_d (q_dot_d - q_dot_hat) - f_hat) / b0`` with
``k_p = omega_c^2, k_d = 2 omega_c`` (the position loop's poles at omega_c).

With ``n = -M0 f`` (eq. 23-24) the LESO is NEC's extended model of eq. 38 and the law is
eq. 51 exactly. What differs is the observer's data: the LESO is driven by the *commanded*
torque u (after the torque limit) and the position alone, as ADRC is defined, while NEC's
observer takes the *measured* motor torque D_m (p_A - p_B) and the speed. So for ADRC the
inner torque loop's lag and any shortfall of the drive are part of f, which it learns only
through q; NEC sees them in the measured torque at once.

Gao, Z. (2003) "Scaling and bandwidth-parameterization based controller tuning", ACC,
pp. 4989-4996; Han, J. (2009) "From PID to active disturbance rejection control", IEEE TIE
56(3), 900-906. Discretised as every observer here (`DiscreteObserver`: exact ZOH model,
current-estimator form, discrete poles e^{-omega_o T}).
"""
from __future__ import annotations

from hydro_observer.estimate import DiscreteObserver, Estimate
from hydro_observer.nec_observer import extended_model

from .control_step import eso_step


class LinearESO:
    """Gao's LESO for one joint on z = [q, q_dot, n] (n = -M0 f [N*m]), input the torque u."""

    def __init__(self, nominal_inertia: float, observer_bandwidth: float,
                 control_period: float) -> None:
        if not observer_bandwidth > 0:
            raise ValueError(f"ADRC observer bandwidth must be > 0 rad/s, got "
                             f"{observer_bandwidth}")
        self.A, B, self.C = extended_model(nominal_inertia, measure_speed=False)
        self.B = B[:, 0]
        self.core = DiscreteObserver.from_poles(self.A, self.C, control_period,
                                                [-observer_bandwidth] * 3)
        self.initialised = False

    def update(self, angle: float, last_torque: float) -> Estimate:
        """
        One period: predict with last step's commanded torque u_{k-1} [N*m] held, correct with q_k.

        The first call starts from [q_0, 0, 0] (`control_step.eso_step`).
        """
        c = self.core
        x = c.x.copy()
        eso_step(c.Phi, c.Gamma, c.M, c.C, self.B, x, self.initialised, float(angle),
                 float(last_torque))
        c.x = x
        self.initialised = True
        q, w, n = x
        return Estimate(angle=float(q), speed=float(w), disturbance=float(n))
