"""
The design rule over a declared range, and the result over the sweep (issue 16).

Measured (`hydro sweep --scenario robust --vary payload_factor=0.5:1.6 --vary
inertia_factor=0.6:1.5 --vary friction_factor=0.5:3 --grid 4`, the design M0 = 1.5 x the
lightest corner's J, inner loop 115 rad/s; NEC with its known bias): NEC's valve saturated in
at most 0.07 % of the steps, chatter 0.046 V median and 0.060 V worst (0.045 V on `nominal`),
no limit cycle, RMS error at most 0.104 x exact linearisation's. Before the known bias, on the
3 x 3 x 3 grid, which has samples at payload 1.05 where exact linearisation's gravity model
is right: at most 0.52 x there
(payload 1.05, inertia 1.5, friction 0.5: EL 1.01 mrad, NEC 0.52 mrad), at most 0.057 x
wherever the payload is off by more than 10 %. `hydro design --scenario robust`: every
corner holds, the worst (payload 0.5, inertia 0.6, friction 3) at 7.9 dB, 31.7 deg, 5.8
periods.
"""
import numpy as np
import pytest

from hydro_controller import batch, design, sweep
from hydro_plant.scenario import resolve

# the paper's comparison; against the strong baselines (laws.STRONG_BASELINES) NEC is 0.66x
# at the median and 1.29x at worst over this range, so issue 16's 0.5x is not claimed for them
# (docs/results.md)
PAPER_BASELINES = ("exact_linearization",)
RANGE = [("payload_factor", 0.5, 1.6), ("inertia_factor", 0.6, 1.5),
         ("friction_factor", 0.5, 3.0)]


def test_the_robust_scenario_takes_m0_at_its_lightest_corner():
    sc = resolve("robust")
    lightest = min(system.drives[0].inertia for _, system in sc.corners())
    assert sc.nominal_inertias[0] == pytest.approx(1.5 * lightest)
    assert sc.nominal_inertias[0] < sc.nominal.drives[0].inertia        # lighter than J


@pytest.mark.slow                  # margins at every corner
def test_the_design_checks_every_corner_and_names_the_worst():
    sc = resolve("robust")
    rows = design.corner_margins(sc, middle_only=True)
    assert len(rows) == 8
    worst = min(rows, key=lambda r: r["score"])
    assert all(r["score"] >= worst["score"] for r in rows)
    # the rule's margins hold at every corner (measured worst score 1.13)
    assert all(not r["short_of_required"] for r in rows), [r["short_of_required"] for r in rows]
    # with M0 at the nominal J the light corners leave the stable region: the design says which
    heavy_m0 = design.with_design(sc, 115.0, 1.0 / 0.355)   # M0 = J of the nominal keel
    bad = [r for r in design.corner_margins(heavy_m0, middle_only=True) if r["short_of_required"]]
    assert bad and all(r["factors"]["payload_factor"] == 0.5
                       and r["factors"]["inertia_factor"] == 0.6 for r in bad)


@pytest.mark.slow
def test_nec_holds_the_whole_range_without_chatter():
    nominal = batch.figures(batch.prepare(resolve("nominal"), "nec"))
    result = sweep.run(resolve("robust"), RANGE, count=3, grid=True,
                       controllers=("nec", *PAPER_BASELINES))
    sat = result.axis_column("nec", "valve_saturation_fraction")
    chatter = result.axis_column("nec", "valve_chatter_V")
    cycles = result.axis_column("nec", "limit_cycle_amplitude_rad")
    assert np.all(sat < 0.02)                                      # measured <= 0.25 %
    assert np.all(chatter <= 1.5 * nominal["valve_chatter_V"])     # measured <= 1.04x
    assert np.all(np.isnan(cycles))                                # no limit cycle
    nec = result.column("nec", "rms_error_rad")
    best = np.min([result.column(b, "rms_error_rad") for b in PAPER_BASELINES], axis=0)
    off = np.abs(result.factors[:, 0] - 1.0) > 0.1                 # the payload model wrong
    assert np.all(nec[off] <= 0.5 * best[off])                     # measured <= 0.057
    assert np.all(nec <= 0.6 * best)                               # measured 0.52 at 1.05


@pytest.mark.slow
def test_the_crane_holds_its_payload_and_friction_range():
    """multi_axis_robust: measured <= 0.11 % saturated, <= 0.068 V, <= 0.185x EL (grid 3)."""
    nominal = batch.figures(batch.prepare(resolve("multi_axis_nominal"), "nec"))
    worst_nominal = max(a["valve_chatter_V"] for a in nominal["axes"].values())
    result = sweep.run(resolve("multi_axis_robust"), [("payload_factor", 0.6, 1.6),
                                                      ("friction_factor", 0.5, 3.0)],
                       count=2, grid=True, controllers=("nec", *PAPER_BASELINES))
    assert np.all(result.axis_column("nec", "valve_saturation_fraction") < 0.02)
    assert np.all(result.axis_column("nec", "valve_chatter_V") <= 1.5 * worst_nominal)
    assert np.all(np.isnan(result.axis_column("nec", "limit_cycle_amplitude_rad")))
    nec = result.column("nec", "rms_position_error_m")
    best = np.min([result.column(b, "rms_position_error_m") for b in PAPER_BASELINES], axis=0)
    assert np.all(nec <= 0.5 * best)
