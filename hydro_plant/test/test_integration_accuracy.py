"""
The fixed-step plant integrator against scipy's solve_ivp at rtol 1e-9.

The issue asks for < 1e-6 rad and < 1e-3 p_S.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hydro_plant import dynamics as dyn
from hydro_plant import parameters as P
from hydro_plant.plant import keel_plant

STEP_TIME, DURATION = 0.2, 2.0


@pytest.mark.parametrize("name, volts", [
    # the keel case integrates 2 s at a tight tolerance (13 s): make test runs it, test-fast not
    pytest.param("keel_vo70", 3.0, marks=pytest.mark.slow), ("bench_rig", 1.0)])
def test_matches_tight_solve_ivp_over_a_valve_step_and_an_impact(name, volts):
    p = P.load(name)
    impacts = [(0.6, 0.3 * p.gravity_moment, 0.05, 0.005)]          # a wave slam at 0.6 s
    plant = keel_plant(p, initial_angle=0.1, impacts=impacts, sensor_noise=False)
    dt, n = plant.control_period, int(round(DURATION / plant.control_period))
    x0 = plant.state.copy()
    fixed = [x0]
    for k in range(n):
        plant.step(0.0 if k * dt < STEP_TIME else volts)
        fixed.append(plant.state.copy())
    fixed = np.array(fixed)

    dx = np.empty(6)

    def f(t, x, u):
        dyn.rhs(x, u, t, plant.constants[0], plant.heel, plant.impacts, plant.sea, dx)
        return dx.copy()

    times = np.arange(n + 1) * dt
    reference, x = [x0], x0
    atol = np.array([1e-12, 1e-12, 1e-3, 1e-3, 1e-12, 1e-10])
    for a, b, u in ((0.0, STEP_TIME, 0.0), (STEP_TIME, DURATION, volts)):
        ia, ib = int(round(a / dt)), int(round(b / dt))
        sol = solve_ivp(f, (a, b), x, args=(u,), method="Radau", rtol=1e-9, atol=atol,
                        t_eval=times[ia:ib + 1], max_step=dt)
        assert sol.success
        reference.extend(sol.y.T[1:])
        x = sol.y[:, -1]
    reference = np.array(reference)
    assert (np.abs(reference[:, 0]).max() > 0.0
            and np.ptp(reference[:, 2]) > 0.05 * p.supply_pressure)
    err = np.abs(reference - fixed).max(axis=0)
    assert err[dyn.Q] < 1e-6
    assert max(err[dyn.PA], err[dyn.PB]) < 1e-3 * p.supply_pressure
