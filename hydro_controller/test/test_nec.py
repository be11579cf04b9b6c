"""NEC gains from the regulator equations (eq. 45-48) and the law (eq. 44 = eq. 51)."""
import numpy as np
import pytest

from hydro_controller.nec import NECDesign, NECGains


@pytest.mark.parametrize("design", [NECDesign(nominal_inertia=1.05e5, controller_bandwidth=6.0),
                                    NECDesign(nominal_inertia=15.0, controller_bandwidth=20.0),
                                    NECDesign(nominal_inertia=1.05e5, design="lqr",
                                              lqr_angle_weight=1.0,
                                              lqr_torque_weight=1e-11)])
def test_regulator_equations_give_eq_49_and_50_for_the_double_integrator(design):
    g = NECGains(design)
    k1, k2 = g.K_x[0]
    assert g.K_w1 == pytest.approx(np.array([[-1.0]]), abs=1e-9)                     # eq. 49
    assert g.K_w2[0] == pytest.approx([-k1, -k2, -design.nominal_inertia], rel=1e-9)  # eq. 50
    assert np.all(np.linalg.eigvals(g.A - g.B @ g.K_x).real < 0)


def test_law_equals_eq_51():
    m0 = 1.05e5
    g = NECGains(NECDesign(nominal_inertia=m0, controller_bandwidth=5.0))
    # eq. 51 writes the gains per unit inertia
    k1, k2 = g.K_x[0] / m0
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, w, n, qd, wd, ad = rng.normal(size=6) * [0.5, 0.1, 1e5, 0.5, 0.1, 0.05]
        eq51 = m0 * (ad + k2 * (wd - w) + k1 * (qd - q)) + n
        assert g.torque(q, w, n, (qd, wd, ad)) == pytest.approx(eq51, rel=1e-9)


def test_poles_design_puts_the_tracking_error_poles_where_asked():
    g = NECGains(NECDesign(nominal_inertia=2.0e4, controller_bandwidth=7.0))
    assert np.allclose(np.poly(g.A - g.B @ g.K_x), np.poly([-7.0, -7.0]))
