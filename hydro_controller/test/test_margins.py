"""
Margins of the linearised sampled loop, and the stability boundary against simulation.

Measured (`hydro margins --scenario nominal`, the default inner loop at 130 rad/s): NEC and
exact linearisation alike GM 6.3-6.7 dB, PM 38-42 deg, delay 6.0-6.7 control periods along
the move (the inner loop, crossing over at ~110 rad/s, limits both); NEC's inertia boundary
at J/M0 = 0.43, and in simulation the valve saturates in 65 % of the steps 10 % below it
(inertia factor 0.39), 0.6 % 10 % above it (0.47).
"""
import math

import numpy as np
import pytest

from hydro_controller import batch, margins
from hydro_plant.scenario import resolve


@pytest.fixture(scope="module")
def nominal():
    return resolve("nominal")


@pytest.fixture(scope="module")
def middle(nominal):
    (point,) = margins.operating_points(nominal, "nec", [4.5])
    return point


def test_the_linearised_plant_is_the_integrator_s_one_period_map(nominal, middle):
    lin = margins.linearise(nominal, "nec", middle)
    pmap = margins.PlantMap(nominal)
    # a small valve step: the linear map predicts the integrator's next state
    du = np.array([0.02])
    exact = (pmap.step(middle.x, middle.u + du, middle.time)
             - pmap.step(middle.x, middle.u, middle.time))
    predicted = lin.Gamma @ du
    scale = np.array([1e-6, 1e-5, 1e3, 1e3, 1e-4, 1e-1])
    assert np.all(np.abs(exact - predicted) <= 1e-3 * np.abs(predicted) + 1e-3 * scale)


def test_margins_show_what_the_loop_does(nominal, middle):
    lin = margins.linearise(nominal, "nec", middle)
    m = margins.margins(lin)
    assert m.stable and m.spectral_radius < 1.0
    # the gain margin is where the closed loop's eigenvalues leave the unit circle
    k = 10 ** (m.gain_margin_dB / 20)
    assert lin.spectral_radius(0.98 * k) < 1.0 < lin.spectral_radius(1.02 * k)
    # the loop gain has unit magnitude at the crossover and the phase margin is its distance
    # from -1 there
    omega = np.array([m.crossover_rad_s])
    loop = lin.loop_gain(omega)[0]
    assert abs(loop) == pytest.approx(1.0, rel=0.01)
    assert math.degrees(abs(math.pi - abs(np.angle(loop)))) == pytest.approx(
        m.phase_margin_deg, abs=1.0)
    assert m.delay_margin_periods >= 2.0 and m.gain_margin_dB >= 6.0 - 0.1


def test_the_noise_to_valve_transfer_adds_up_per_sensor(nominal, middle):
    lin = margins.linearise(nominal, "nec", middle)
    std = margins.sensor_noise(nominal)
    total = lin.noise_to_valve(std)[0]
    parts = []
    for k in range(3):
        only = np.zeros_like(std)
        only[k] = std[k]
        parts.append(lin.noise_to_valve(only)[0])
    # independent white sensors: variances add
    assert total == pytest.approx(math.sqrt(sum(p * p for p in parts)), rel=1e-6)
    # at the move the predicted step-to-step noise is below the 0.1 V the valve may see
    assert 0.0 < total < 0.1


@pytest.mark.slow
def test_the_inertia_boundary_matches_where_simulation_starts_to_chatter(nominal, middle):
    """Within 10 %: the sim chatters 10 % below the predicted J/M0 and not 10 % above."""
    predicted = margins.boundary(nominal, "nec", middle, "inertia_factor", 0.1, 1.0)
    assert predicted is not None and 0.2 < predicted < 0.8        # measured 0.432
    below, above = (batch.figures(batch.prepare(nominal.with_truth(inertia_factor=f), "nec"))
                    for f in (0.9 * predicted, 1.1 * predicted))
    assert below["valve_saturation_fraction"] > 0.05               # measured 65 %
    assert below["valve_chatter_V"] > 3 * above["valve_chatter_V"]
    assert above["valve_saturation_fraction"] < 0.02               # measured 0.6 %
    assert above["limit_cycle_amplitude_rad"] is None
