"""
The valve figures: chatter, saturation and the limit-cycle detector, on signals and on runs.

Measured (`mismatch` with a lighter keel, payload 0.75, inertia 0.8, friction 0.5, noise on,
with the inner loop as before issue 16, no demand filter): NEC's valve saturated in 37 % of
the steps, chatter 0.99 V, a limit cycle of 0.043 mrad at 20.5 Hz in the tracking error; on
`nominal` none.
"""
import dataclasses

import numpy as np
import pytest

from hydro_controller import batch, sweep
from hydro_controller.valve_figures import limit_cycle, valve_chatter, window_steps
from hydro_plant.scenario import resolve

T = 1e-3                                     # s
TAIL = np.arange(window_steps(T, 10 ** 6)) * T


def test_chatter_is_the_rms_step_to_step_change():
    # a command alternating between +a and -a changes by 2a every step
    assert valve_chatter(np.array([1.5, -1.5] * 50)) == pytest.approx(3.0)
    # a ramp of 0.01 V per step: 0.01 V, whatever its offset
    assert valve_chatter(4.0 + 0.01 * np.arange(100)) == pytest.approx(0.01)
    # a missing step (a realtime run) is skipped, not counted as a jump
    assert valve_chatter(np.array([0.0, 0.1, np.nan, 0.3, 0.4])) == pytest.approx(0.1)


def test_a_sustained_line_is_a_limit_cycle_with_its_amplitude_and_frequency():
    rng = np.random.default_rng(1)
    e = 40e-6 * np.sin(2 * np.pi * 21.3 * TAIL) + 5e-6 * rng.standard_normal(TAIL.size)
    e += 2e-3 + 1e-4 * TAIL                  # an offset and a drift do not matter
    amplitude, frequency = limit_cycle(e, T)
    assert amplitude == pytest.approx(40e-6, rel=0.15)   # the Hann window's scalloping < 15 %
    assert frequency == pytest.approx(21.3, abs=0.5)     # 0.5 Hz bins over 2 s


@pytest.mark.parametrize("what, e", [
    ("white noise", 20e-6 * np.random.default_rng(2).standard_normal(TAIL.size)),
    ("too small", 3e-6 * np.sin(2 * np.pi * 20 * TAIL)),
    ("decaying transient", 200e-6 * np.exp(-TAIL / 0.3) * np.sin(2 * np.pi * 12 * TAIL)),
    ("slow tracking residual", 200e-6 * np.sin(2 * np.pi * 0.8 * TAIL)),
])
def test_noise_transients_and_slow_residuals_are_no_limit_cycle(what, e):
    assert limit_cycle(e, T) == (None, None), what


def test_the_light_keel_chatters_where_nominal_does_not():
    light = resolve("mismatch").with_truth(payload_factor=0.75, inertia_factor=0.8,
                                           friction_factor=0.5)
    # the inner loop as before issue 16 (no demand filter), where this shows
    unfiltered = {"torque_filter_bandwidth": 0.0}
    got = {name: batch.figures(batch.prepare(
        dataclasses.replace(sc, controller={**sc.controller, **unfiltered}), "nec"))
        for name, sc in (("nominal", resolve("nominal")), ("light", light))}
    assert got["nominal"]["limit_cycle_amplitude_rad"] is None
    assert got["nominal"]["valve_saturation_fraction"] < 0.01
    cycle = got["light"]
    assert cycle["valve_saturation_fraction"] > 0.2                  # measured 0.37
    assert cycle["valve_chatter_V"] > 2 * got["nominal"]["valve_chatter_V"]
    assert cycle["limit_cycle_amplitude_rad"] > 1e-5                 # measured 43 urad
    assert 10.0 < cycle["limit_cycle_frequency_Hz"] < 40.0           # measured 20.5 Hz


def test_the_sweep_summary_has_the_valve():
    ranges = [("payload_factor", 0.75, 1.3)]
    result = sweep.run(resolve("mismatch"), ranges, count=2, grid=True, controllers=("nec",))
    s = result.summary()["nec"]
    sat = result.axis_column("nec", "valve_saturation_fraction")
    assert s["valve_saturation_fraction"]["worst"] == pytest.approx(sat.max())
    assert s["valve_chatter_V"]["median"] > 0
    assert 0 <= s["limit_cycle_samples"] <= 2
