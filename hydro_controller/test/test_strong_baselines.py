"""
The strong baselines (issue 15): each law does what its equations promise, and the claims.

Figures measured with `hydro sim --scenario S --controller all` (12 s, noise on).
"""
import math

import numpy as np
import pytest

from hydro_controller.adrc import LinearESO
from hydro_controller.arc import AdaptiveRobust, ARCDesign, max_gravity_torques
from hydro_controller.closed_loop import run
from hydro_controller.integral_action import IntegralAction, integral_gains
from hydro_controller.laws import STRONG_BASELINES as STRONG
from hydro_controller.laws import ControlLaw
from hydro_plant.scenario import resolve


def test_integral_gains_put_all_three_error_poles_at_minus_omega_c():
    k_p, k_v, k_i = integral_gains(6.0)
    # e''' + k_v e'' + k_p e' + k_i e = 0
    assert np.allclose(np.poly([-6.0] * 3), [1.0, k_v, k_p, k_i])


def test_the_integrator_stops_in_the_direction_of_a_saturated_command_only():
    action = IntegralAction(control_period=1e-3, joints=2)
    action.saturated(np.array([1.0, -1.0]))
    # joint 0 cut at its upper limit: a positive error would push further, a negative one unwinds
    action.update(np.array([0.2, 0.2]))
    assert action.integral.tolist() == [0.0, pytest.approx(2e-4)]
    action.update(np.array([-0.1, -0.1]))
    assert action.integral.tolist() == [pytest.approx(-1e-4), pytest.approx(2e-4)]


def test_the_leso_has_gaos_poles_and_finds_a_constant_disturbance():
    m0, omega_o, T = 1.05e5, 100.0, 1e-3
    eso = LinearESO(m0, omega_o, T)
    assert np.allclose(eso.core.equivalent_poles.real, -omega_o, rtol=1e-3)
    # a double integrator M0 q_ddot = u - n with n = 5 kN m and a known input
    n, q, w, u = 5000.0, 0.1, 0.0, 2000.0
    for k in range(int(0.2 / T)):
        est = eso.update(q, u if k else 0.0)
        a = (u - n) / m0
        q, w = q + w * T + 0.5 * a * T * T, w + a * T
    # three poles at -100 rad/s: settled within 0.2 s to far better than 1 %
    assert est.disturbance == pytest.approx(n, rel=1e-3)


def _rigid_keel_with_arc(theta_true, seconds=40.0, T=1e-3):
    """ARC on J q_ddot = tau - theta_1 G sin q - theta_2 tanh(q_dot/v_s), the nominal keel's J."""
    sc = resolve("nominal")
    drive = sc.nominal.drives[0]
    gravity = max_gravity_torques(sc.nominal.mechanics, sc.nominal.joints, 0.0)
    design = ARCDesign.for_scenario(sc, 6.0, gravity)
    arc = AdaptiveRobust(design, T)
    J, G, v_s = drive.inertia, drive.gravity_moment, drive.friction_smoothing_velocity
    q, w, errors, inside = 0.3, 0.0, [], True
    for k in range(int(seconds / T)):
        t = k * T
        ref = np.array([[0.3 * math.cos(0.5 * t), -0.15 * math.sin(0.5 * t),
                         -0.075 * math.cos(0.5 * t)]])
        tau = arc.torques(np.array([q]), np.array([w]), ref, np.array([G * math.sin(ref[0, 0])]),
                          np.zeros(1))[0]
        a = (tau - theta_true[0] * G * math.sin(q) - theta_true[1] * math.tanh(w / v_s)
             - drive.viscous_friction * w) / J
        q, w = q + w * T + 0.5 * a * T * T, w + a * T
        errors.append(ref[0, 0] - q)
        inside &= bool(np.all(arc.theta >= design.lower) and np.all(arc.theta <= design.upper))
    return arc, np.array(errors), inside


def test_arc_learns_the_gravity_scale_and_stays_in_its_projection_box():
    arc, errors, inside = _rigid_keel_with_arc((1.3, 6000.0))
    assert inside
    assert arc.theta[0, 0] == pytest.approx(1.3, abs=0.03)      # weighed 1.0, truth 1.3
    # the last 10 s: unadapted, the 30 % gravity error (36 kN m at 0.3 rad) alone would leave
    # 36e3 / (J w_c^2) = 9.5 mrad; measured 0.13 mrad, the friction reversals' share
    assert np.max(np.abs(errors[-10000:])) < 2.5e-4


def test_arc_projection_holds_theta_at_the_bound_when_the_truth_is_outside():
    arc, _, inside = _rigid_keel_with_arc((2.6, 2000.0), seconds=20.0)
    assert inside and arc.theta[0, 0] == pytest.approx(2.0)     # the box's upper bound


def test_a_redesign_keeps_what_a_stateful_law_has_learnt():
    sc = resolve("mismatch")
    for name in STRONG:
        law = ControlLaw(name, sc)
        readings = sc.nominal.readings([0.5], [0.0], [1.0e5])
        for _ in range(50):
            law.commands(readings, None, np.array([[0.52, 0.0, 0.0]]), 0.0)
        again = ControlLaw(name, sc, controller_bandwidth=4.0)
        again.set_state(law.get_state())
        for key, value in law.get_state().items():
            assert np.array_equal(again.get_state()[key], value), (name, key)
        assert any(np.any(v != 0) for v in law.get_state().values()), name


@pytest.fixture(scope="module")
def table():
    return {sc: {law: run(resolve(sc), law).metrics["rms_error_rad"]
                 for law in ("nec", "pd", *STRONG)} for sc in ("nominal", "mismatch", "impact")}


@pytest.mark.slow
def test_nec_beats_the_best_strong_baseline_where_the_model_is_wrong(table):
    # measured (NEC with its integral, every law at omega_c 6 rad/s): mismatch NEC 0.061 mrad vs
    # best 0.582 (arc) -> 0.10; impact 0.109 vs 0.457 (adrc) -> 0.24 (issue 32's aim: <= 0.5)
    for scenario in ("mismatch", "impact"):
        best = min(table[scenario][law] for law in STRONG)
        assert table[scenario]["nec"] < 0.5 * best, scenario


@pytest.mark.slow
def test_with_the_exact_model_nec_comes_within_a_fifth_of_the_best(table):
    # the honest other side: on nominal (model exact) ARC tracks to 0.0198 mrad, computed torque
    # with an integrator to 0.0206, NEC with its integral to 0.0237 (1.20x; the speed sensor's
    # noise through its observer: noise-free 0.0202 against 0.0199 and 0.0186); NEC as the
    # paper has it, which does not integrate out the inner loop's torque error, 0.288
    from hydro_controller.laws import paper_form

    best = min(table["nominal"][law] for law in STRONG)
    assert 1.0 < table["nominal"]["nec"] / best < 1.3
    assert run(paper_form(resolve("nominal")), "nec").metrics["rms_error_rad"] > 5 * best


@pytest.mark.slow
def test_the_known_bias_makes_nec_better_than_the_papers_form(table):
    # the nominal model's h(q, q_dot, heel) as a known input of the observer, the integral kept:
    # measured 0.123 -> 0.024 (nominal), 0.165 -> 0.061 (mismatch), 0.162 -> 0.109 (impact)
    import dataclasses

    for scenario in ("nominal", "mismatch", "impact"):
        sc = resolve(scenario)
        unknown = dataclasses.replace(sc, observer={**sc.observer, "known_bias": False})
        assert table[scenario]["nec"] < 0.85 * run(unknown, "nec").metrics["rms_error_rad"]


@pytest.mark.slow
def test_pd_with_gravity_feed_forward_holds_the_keel_against_its_weight(table):
    sc = resolve("nominal")
    drive, m0 = sc.nominal.drives[0], sc.nominal_inertias[0]
    sag = drive.gravity_moment * math.sin(math.radians(30.0)) / (m0 * 6.0 ** 2)
    # a PD without the feed-forward would sag 32 mrad at 30 deg; with it, measured 1.9 mrad RMS
    assert table["nominal"]["pd"] < 0.1 * sag


@pytest.mark.slow
def test_adrc_observer_bandwidth_is_the_fastest_that_keeps_the_valve_quiet():
    # the rule of docs/laws.md: the largest omega_o of 25, 50, 100, 150, 200 rad/s whose valve
    # chatter on nominal stays within the 0.1 V RMS step to step allowed for sensor noise at the
    # valve (issue 16); measured 0.086 V at 100, 0.158 V at 150
    import dataclasses

    sc = resolve("nominal")
    assert sc.controller["adrc_observer_bandwidth"] == 100.0

    def chatter(omega_o):
        s = dataclasses.replace(sc, controller={**sc.controller,
                                                "adrc_observer_bandwidth": omega_o})
        return run(s, "adrc").metrics["valve_chatter_V"]

    assert chatter(100.0) <= 0.1 < chatter(150.0)
