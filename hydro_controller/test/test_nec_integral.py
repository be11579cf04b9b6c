"""
NEC with integral action on its position error (`nec`, `controller.nec_integral_bandwidth`).

The paper's NEC (eq. 51) feeds its observer the *measured* torque, so the inner
load-pressure loop's torque error never reaches n_hat and stays as a tracking error; an
integral of q_d - q (the internal model of a constant) removes it. Measured on `nominal`
(`hydro sim --scenario nominal --controller all`, omega_c 6 rad/s for every law): NEC as
the paper has it 0.168 mrad RMS, with the integral (its pole at omega_c, the default) 0.024,
computed torque with an integrator 0.021.
"""
import dataclasses

import numpy as np
import pytest

from hydro_controller.closed_loop import run
from hydro_controller.control_step import ControlState, law_torques
from hydro_controller.laws import ControlLaw, paper_form
from hydro_controller.nec import NECDesign, NECGains
from hydro_plant.scenario import resolve


def with_integral(scenario, omega_i: float = 6.0):
    return dataclasses.replace(scenario, controller={**scenario.controller,
                                                     "nec_integral_bandwidth": omega_i})


@pytest.mark.parametrize("m0, omega_c, omega_i", [(1.05e5, 6.0, 6.0), (15.0, 20.0, 1.0)])
def test_the_integral_form_puts_the_error_poles_where_asked(m0, omega_c, omega_i):
    g = NECGains(NECDesign(nominal_inertia=m0, controller_bandwidth=omega_c,
                           integral_bandwidth=omega_i))
    # the augmented loop [q, q_dot, xi], xi_dot = q_d - q, closed by u = -K_x x - K_i xi
    a = np.array([[0.0, 1.0, 0.0], [-g.K_x[0, 0] / m0, -g.K_x[0, 1] / m0, -g.K_i / m0],
                  [-1.0, 0.0, 0.0]])
    assert np.allclose(np.poly(a), np.poly([-omega_c, -omega_c, -omega_i]), rtol=1e-9)
    # the regulator equations still give eq. 49-50 on the closed loop's K_x
    assert g.K_w1 == pytest.approx(np.array([[-1.0]]), abs=1e-9)
    assert g.K_w2[0] == pytest.approx([-g.K_x[0, 0], -g.K_x[0, 1], -m0], rel=1e-9)
    # so the law is M0 (q_ddot_d + k_v e_dot + k_p e + k_i xi) + n_hat, (s + w_c)^2 (s + w_i)
    k_v, k_p = 2 * omega_c + omega_i, omega_c ** 2 + 2 * omega_c * omega_i
    k_i = omega_c ** 2 * omega_i
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, w, n, qd, wd, ad, xi = rng.normal(size=7) * [0.5, 0.1, 1e5, 0.5, 0.1, 0.05, 0.01]
        textbook = m0 * (ad + k_v * (wd - w) + k_p * (qd - q) + k_i * xi) + n
        assert g.torque(q, w, n, (qd, wd, ad), xi) == pytest.approx(textbook, rel=1e-9)


def test_without_the_integral_nec_is_eq_51_and_integrates_nothing():
    sc = resolve("nominal")
    paper, integral = ControlLaw("nec", paper_form(sc)), ControlLaw("nec", with_integral(sc))
    assert paper.design.gains[0, 6] == 0.0 and integral.design.gains[0, 6] < 0.0
    assert "integral" not in paper.get_state() and "integral" in integral.get_state()
    reference = np.array([[0.1, 0.0, 0.0]])
    estimate = np.array([[0.0, 0.0, 0.0]])
    for law in (paper, integral):
        state = ControlState.initial(law.design)
        for _ in range(5):
            law_torques(law.design, state, np.zeros(1), np.zeros(1), 0.0, reference,
                        estimate, np.empty(1))
        # 5 periods of a 0.1 rad error: 5e-4 rad s in the integral, or none
        expected = 5 * 0.1 * sc.control_period if law is integral else 0.0
        assert state.integral[0] == pytest.approx(expected, rel=1e-12)


def test_switching_the_integral_on_live_starts_it_at_zero_and_keeps_the_filter():
    from hydro_controller.controller_core import ControllerCore

    sc = resolve("nominal")
    core = ControllerCore("nec", with_integral(sc, 0.0), {})
    core.step([0.0], [0.0], [1e4], [[0.01, 0.0, 0.0]], [[0.0], [0.0], [0.0]], 0.0)
    filters = core.law.get_state()["torque_loops"].copy()
    core.redesign(nec_integral_bandwidth=6.0)
    state = core.law.get_state()
    assert np.array_equal(state["torque_loops"], filters)
    assert state["integral"][0] == 0.0
    core.step([0.0], [0.0], [1e4], [[0.01, 0.0, 0.0]], [[0.0], [0.0], [0.0]], 0.0)
    assert core.law.get_state()["integral"][0] == pytest.approx(0.01 * sc.control_period)


@pytest.mark.slow                  # four 12 s runs, ~8 s
def test_the_integral_removes_the_torque_error_nec_cannot_see():
    """On the model (nominal) and off it (mismatch), from the same NEC and observer."""
    for name, bound in (("nominal", 0.25), ("mismatch", 0.5)):
        sc = resolve(name)
        paper = run(with_integral(sc, 0.0), "nec").metrics["rms_error_rad"]
        integral = run(with_integral(sc), "nec").metrics
        # measured: nominal 0.168 -> 0.024 mrad, mismatch 0.232 -> 0.061
        assert integral["rms_error_rad"] < bound * paper, name
        valve = integral["axes"]["keel_cant"]
        assert valve["valve_chatter_V"] <= 0.1 and valve["valve_saturation_fraction"] == 0
