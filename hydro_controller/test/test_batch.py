"""
The compiled closed loop against the reference loop, and the robustness claim over a range.

Measured (mismatch scenario, 12 s, noise on): every figure of the compiled loop equals
closed_loop.run's to < 1e-12 relative. Over a 3 x 3 grid of payload 0.6..1.6 and friction
0.5..3: NEC's RMS error 0.18..0.69 mrad, exact linearisation's 2.5..14.8 mrad; NEC / EL at
most 0.072 (at payload 1.1, where the nominal model is nearly right).
"""
import numpy as np
import pytest

from hydro_controller import batch, sweep
from hydro_controller.closed_loop import run
from hydro_plant.scenario import resolve


@pytest.mark.parametrize("scenario", ["mismatch", "impact", "offshore"])
@pytest.mark.parametrize("controller", batch.LAWS)
def test_compiled_loop_equals_the_reference_loop(scenario, controller):
    sc = resolve(scenario)
    reference = run(sc, controller, duration=3.0).metrics
    import dataclasses

    got = batch.figures(batch.prepare(dataclasses.replace(sc, duration=3.0), controller))
    got.pop("axes")
    for name, value in got.items():
        if reference[name] is None:
            assert value is None, name
        else:
            assert value == pytest.approx(reference[name], rel=1e-9, abs=1e-12), name


def test_with_truth_changes_the_plant_not_the_design():
    sc = resolve("mismatch")
    heavy = sc.with_truth(payload_factor=1.6)
    assert (heavy.nominal == sc.nominal
            and heavy.truth.drives[0].keel_mass
            == pytest.approx(1.6 * sc.nominal.drives[0].keel_mass))
    # friction x3 kept
    assert (heavy.truth.drives[0].coulomb_friction_positive
            == sc.truth.drives[0].coulomb_friction_positive)
    with pytest.raises(ValueError, match="unknown truth factor"):
        sc.with_truth(mass=2.0)


@pytest.fixture(scope="module")
def grid():
    ranges = [("payload_factor", 0.6, 1.6), ("friction_factor", 0.5, 3.0)]
    return sweep.run(resolve("mismatch"), ranges, count=3, grid=True)


def test_nec_is_robust_over_the_whole_range_where_exact_linearization_is_not(grid):
    nec = grid.column("nec", "rms_error_rad")
    el = grid.column("exact_linearization", "rms_error_rad")
    assert len(nec) == 9 and np.all(np.isfinite(nec))
    assert nec.max() < 1.0e-3                     # measured 0.69 mrad at payload 0.6
    # the paper's claim, at every point (measured <= 0.072)
    assert np.all(nec / el < 0.2)
    payload = grid.factors[:, 0]
    off, near = np.abs(payload - 1.0) > 0.3, np.abs(payload - 1.0) < 0.2
    assert el[off].min() > 3 * el[near].max()     # EL degrades with the model error (measured 4x)


def test_monte_carlo_samples_are_seeded_and_within_the_ranges():
    ranges = [("payload_factor", 0.6, 1.6), ("friction_factor", 0.5, 3.0)]
    a, b = sweep.samples(ranges, 64, seed=3), sweep.samples(ranges, 64, seed=3)
    assert np.array_equal(a, b) and not np.array_equal(a, sweep.samples(ranges, 64, seed=4))
    assert (a[:, 0].min() >= 0.6 and a[:, 0].max() <= 1.6
            and a[:, 1].min() >= 0.5 and a[:, 1].max() <= 3.0)
    with pytest.raises(ValueError, match="cannot vary"):
        sweep.parse_range("stribeck=0:1")
    with pytest.raises(ValueError, match="LOW <= HIGH"):
        sweep.parse_range("payload_factor=2:1")


@pytest.mark.parametrize("scenario", ["multi_axis"])
@pytest.mark.parametrize("controller", batch.LAWS)
def test_compiled_loop_equals_the_reference_loop_for_the_crane(scenario, controller):
    """The same kernel for three coupled joints: every joint's figures and the end point's."""
    import dataclasses

    sc = dataclasses.replace(resolve(scenario), duration=2.0)
    reference = run(sc, controller).metrics
    got = batch.figures(batch.prepare(sc, controller))
    for name in ("rms_position_error_m", "max_position_error_m"):
        assert got[name] == pytest.approx(reference[name], rel=1e-9), name
    assert got["rms_position_error_xyz_m"] == pytest.approx(reference["rms_position_error_xyz_m"],
                                                            rel=1e-9)
    for joint, figures in got["axes"].items():
        for name, value in figures.items():
            want = reference["axes"][joint][name]
            if want is None:
                assert value is None, (joint, name)
            else:
                assert value == pytest.approx(want, rel=1e-9, abs=1e-12), (joint, name)
