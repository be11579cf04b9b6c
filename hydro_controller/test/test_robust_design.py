"""
The design rule over a declared range, and the result over the sweep (issue 16).

`hydro design --scenario robust --controller nec exact_linearization_integral adrc arc
exact_linearization` (about 6 min): M0 = 1.5 x the lightest corner's J, the inner loop at
115 rad/s; per law the outer loop, observer and load-pressure integral it chose are in
robust.yaml's `tuning:` (NEC: omega_c 6 rad/s, a 1 rad/s load-pressure integral, LQE
intensity 1e9). Measured over the sweep (`hydro sweep --scenario robust --vary
payload_factor=0.5:1.6 --vary inertia_factor=0.6:1.5 --vary friction_factor=0.5:3 --grid 4`):
NEC's valve saturated in at most 0.07 % of the steps, chatter at most 0.060 V (0.045 V on
`nominal`), no limit cycle; NEC / the best strong baseline median 0.367, worst 0.689 (at
payload 0.87, inertia 0.6, friction 0.5), better in 64 of 64, at most 0.5x in 52: the 0.5x
is not met inside the margins. With a 2 rad/s load-pressure integral it is (worst 0.452x),
but the heavy corner's phase margin is then 22.5 deg (docs/results.md).
"""
import numpy as np
import pytest

from hydro_controller import batch, design, margins, sweep
from hydro_controller.laws import STRONG_BASELINES
from hydro_plant.scenario import resolve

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


HEAVY = {"payload_factor": 1.6, "inertia_factor": 1.5, "friction_factor": 0.5}


def test_every_law_gets_the_same_candidates():
    sc = resolve("robust")
    nec, eli = design.candidates(sc, "nec"), design.candidates(sc, "exact_linearization_integral")
    assert nec[0] == sc.tuning["nec"] | {"controller_bandwidth": 6.0,     # its own first
                                         "nec_integral_bandwidth": 0.0}
    outer = lambda c: {(e["controller_bandwidth"], e["pressure_integral_bandwidth"])  # noqa
                       for e in c}
    assert outer(nec) == outer(eli) == outer(design.candidates(sc, "adrc"))
    # NEC: x 3 observers x 3 forms (eq. 51, its integral's pole at 1 or 6 rad/s)
    assert len(nec) == 9 * len(eli) == 108
    assert len({tuple(sorted(e.items())) for e in nec}) == 108


@pytest.mark.slow                  # margins at two corners, ~8 s
def test_nec_with_its_integral_loses_the_heavy_corners_and_the_design_says_so():
    """
    Over `robust` the rule keeps NEC as the paper has it (eq. 51, in robust.yaml).

    With the integral at (s + omega_c)^3 the heaviest keel's loop is unstable (measured:
    spectral radius 1.0000,
    gain margin 0 dB, a 4 Hz limit cycle in the run with the valve saturated in 3.9 % of the
    steps); at every other corner its margins hold and it tracks about 2x better (0.09-0.17
    against 0.17-0.33 mrad RMS).
    """
    sc = resolve("robust")
    assert sc.for_law("nec").controller["nec_integral_bandwidth"] == 0.0
    tuned = design.with_tuning(sc, "nec", {**sc.tuning["nec"], "nec_integral_bandwidth": 6.0})
    light = {"payload_factor": 0.5, "inertia_factor": 0.6, "friction_factor": 3.0}
    heavy = {"payload_factor": 1.6, "inertia_factor": 1.5, "friction_factor": 3.0}
    short = {}
    for name, factors in (("light", light), ("heavy", heavy)):
        truth = tuned.with_truth(**factors)
        result = margins.analyse(truth, "nec", [margins.move_times(truth)[1]], boundaries=False)
        short[name] = result["joints"]["keel_cant"]["short_of_required"]
    assert short["light"] == [] and any("unstable" in m for m in short["heavy"]), short


@pytest.mark.slow                  # two candidates at every corner: runs and margins, ~40 s
def test_the_rule_keeps_the_margins_before_the_error():
    """A 2 rad/s load-pressure integral tracks better but leaves the heavy corner short."""
    sc = resolve("robust")
    chosen = dict(sc.tuning["nec"])
    faster = {**chosen, "pressure_integral_bandwidth": 2.0}
    out = design.tune(sc, "nec", entries=[chosen, faster])
    by = {t["tuning"]["pressure_integral_bandwidth"]: t for t in out["tried"]}
    assert by[2.0]["worst_rms"] < 0.95 * by[1.0]["worst_rms"]     # measured 0.324 vs 0.359 mrad
    assert by[2.0]["worst_score"] < 1.0                            # measured 0.75
    assert out["holds"] and out["tuning"] == chosen
    assert by[1.0]["worst_score_along_the_move"] >= 1.0            # measured 1.04


@pytest.mark.slow                  # 5 laws x 64 samples on the compiled loop, ~45 s
def test_nec_over_the_whole_range_against_every_baseline():
    nominal = batch.figures(batch.prepare(resolve("nominal"), "nec"))
    sc = resolve("robust")
    result = sweep.run(sc, RANGE, count=4, grid=True,
                       controllers=("nec", *PAPER_BASELINES, *STRONG_BASELINES))
    sat = result.axis_column("nec", "valve_saturation_fraction")
    chatter = result.axis_column("nec", "valve_chatter_V")
    cycles = result.axis_column("nec", "limit_cycle_amplitude_rad")
    assert np.all(sat < 0.02)                                      # measured <= 0.07 %
    assert np.all(chatter <= 1.5 * nominal["valve_chatter_V"])     # measured <= 1.33x
    assert np.all(np.isnan(cycles))                                # no limit cycle
    nec = result.column("nec", "rms_error_rad")
    paper = result.column("exact_linearization", "rms_error_rad")
    assert np.all(nec <= 0.2 * paper)                              # measured <= 0.125
    best = np.min([result.column(b, "rms_error_rad") for b in STRONG_BASELINES], axis=0)
    ratio = nec / best
    assert np.all(ratio < 0.75) and np.median(ratio) < 0.45        # measured 0.689, 0.367
    # issue 16's 0.5x is not met inside the margins: near the weighed payload (0.87) computed
    # torque with an integrator holds a nearly right model (docs/results.md)
    near = np.isclose(result.factors[:, 0], 0.5 + 1.1 / 3)
    assert np.all(ratio[~near] <= 0.5) and ratio[near].max() > 0.6    # 12 of its 16 above
    # what bounds NEC there is the P load-pressure loop's torque lag: a 2 rad/s integral
    # meets 0.5x at every sample, and takes the heavy corner's phase margin below 30 deg
    faster = design.with_tuning(sc, "nec", {**sc.tuning["nec"],
                                            "pressure_integral_bandwidth": 2.0})
    fast = sweep.run(faster, RANGE, count=4, grid=True, controllers=("nec",))
    assert np.all(fast.column("nec", "rms_error_rad") <= 0.5 * best)   # measured <= 0.452
    heavy = faster.with_truth(**HEAVY)
    mid = margins.analyse(heavy, "nec", [margins.move_times(heavy)[1]], boundaries=False)
    assert mid["joints"]["keel_cant"]["worst"]["phase_margin_deg"] < 30.0   # measured 22.5


@pytest.mark.slow                  # 5 laws x 16 samples of the crane's 10 s move, ~30 s
def test_the_crane_over_its_payload_and_friction_range_against_every_baseline():
    """
    multi_axis_robust, each law tuned by the rule (its tuning:), grid 4.

    Measured: NEC's valves 0.00 % saturated, chatter <= 0.048 V, no limit cycle; NEC / the
    best strong baseline median 0.321, worst 0.941 (payload 0.93, friction 1.33: next to the
    model, where computed torque with an integrator is nearly exact), better in 16 of 16, at
    most 0.5x in 11; NEC / exact linearisation <= 0.042.
    """
    nominal = batch.figures(batch.prepare(resolve("multi_axis_nominal"), "nec"))
    worst_nominal = max(a["valve_chatter_V"] for a in nominal["axes"].values())
    crane_range = [("payload_factor", 0.6, 1.6), ("friction_factor", 0.5, 3.0)]
    result = sweep.run(resolve("multi_axis_robust"), crane_range, count=4, grid=True,
                       controllers=("nec", *PAPER_BASELINES, *STRONG_BASELINES))
    assert np.all(result.axis_column("nec", "valve_saturation_fraction") < 0.02)
    assert np.all(result.axis_column("nec", "valve_chatter_V") <= 1.5 * worst_nominal)
    assert np.all(np.isnan(result.axis_column("nec", "limit_cycle_amplitude_rad")))
    nec = result.column("nec", "rms_position_error_m")
    assert np.all(nec <= 0.1 * result.column("exact_linearization", "rms_position_error_m"))
    best = np.min([result.column(b, "rms_position_error_m") for b in STRONG_BASELINES], axis=0)
    ratio = nec / best
    assert np.all(ratio < 1.0) and np.median(ratio) < 0.4
    assert np.sum(ratio <= 0.5) >= 11
    # issue 16's 0.5x is not met everywhere: the worst is the sample nearest the model
    nearest = np.argmin(np.abs(result.factors[:, 0] - 1.0) + np.abs(result.factors[:, 1] - 1.0))
    assert np.argmax(ratio) == nearest and ratio[nearest] > 0.5


@pytest.mark.slow                  # 4 laws at 9 + 5 points of the keel and the crane, ~35 s
def test_next_to_the_model_nec_is_not_the_best_and_the_design_says_where():
    """
    `hydro design`'s comparison adds the nominal model itself to the corners.

    The sweep's grids never hit it (0.87 and 1.23 around the weighed payload). Measured: the
    keel's corners 0.17-0.29x, the model 7.7x (computed torque + integral 0.023 mrad, NEC
    0.175); the crane's corners 0.22-0.37x, the model 2.4x. Along the keel's payload with the
    rest at the model: 0.40x at 0.8, 0.79x at 0.9, 1.5x at 0.95, 0.97x at 1.1, 0.52x at 1.2.
    """
    laws = ("nec", *STRONG_BASELINES)
    for name, corners_at_most, model_at_least in (("robust", 0.35, 5.0),
                                                  ("multi_axis_robust", 0.45, 2.0)):
        sc = resolve(name)
        out = design.compare({law: sc for law in laws}, "nec")
        model = [p for p in out["points"] if p["model"]]
        assert len(model) == 1 and set(model[0]["factors"].values()) == {1.0}
        corners = [p["ratio"] for p in out["points"] if not p["model"]]
        assert len(corners) == 2 ** len(sc.uncertainty)
        assert max(corners) <= corners_at_most, (name, corners)
        assert model[0]["ratio"] >= model_at_least, (name, model[0])
        assert model[0]["best_other"] == "exact_linearization_integral"
    # a payload 20 % off the model is enough for NEC to gain again
    sc = resolve("robust")
    off = [sc.with_truth(payload_factor=p, inertia_factor=1.0, friction_factor=1.0)
           for p in (0.8, 1.2)]
    nec = np.array([r["rms_error_rad"] for r in batch.run_many(off, "nec")])
    best = np.min([[r["rms_error_rad"] for r in batch.run_many(off, b)]
                   for b in STRONG_BASELINES], axis=0)
    assert np.all(nec / best < 0.6), nec / best               # measured 0.40, 0.52
