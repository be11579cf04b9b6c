"""Trajectories: derivatives consistent with q_d, and every limit kept whatever is asked."""
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from hydro_controller.trajectory import DEFAULT_LIMITS, Limits, make_trajectory, sample_array

SPECS = [
    {"kind": "tack", "start_deg": 30, "end_deg": -30, "start_time": 0.5, "move_time": 8.0},
    # asked too fast
    {"kind": "tack", "start_deg": -35, "end_deg": 35, "start_time": 0.0, "move_time": 1.0},
    {"kind": "step", "start_deg": 0, "end_deg": 12},
    {"kind": "quintic", "start_deg": 5, "end_deg": -20, "start_time": 1.0, "move_time": 4.0},
    {"kind": "ramp", "start_deg": -10, "end_deg": 25, "start_time": 0.2, "speed_deg_s": 40.0},
    {"kind": "sine", "offset_deg": 5, "amplitude_deg": 25, "period": 3.0, "start_time": 0.3},
]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s["kind"])
def test_derivatives_integrate_to_the_profile_and_limits_hold(spec):
    tr = make_trajectory(spec)
    t = np.arange(0.0, 30.0, 1e-3)
    s = sample_array(tr, t)
    q_from_w = s[0, 0] + cumulative_trapezoid(s[:, 1], t, initial=0.0)
    w_from_a = s[0, 1] + cumulative_trapezoid(s[:, 2], t, initial=0.0)
    assert np.abs(q_from_w - s[:, 0]).max() < 1e-6
    lim = DEFAULT_LIMITS
    # the trapezoid rule errs by a*dt/2 where the acceleration jumps (the ramp's blends)
    assert np.abs(w_from_a - s[:, 1]).max() < 1e-5 + 2 * lim.acceleration * 1e-3
    assert np.abs(s[:, 0]).max() <= lim.angle + 1e-12
    assert np.abs(s[:, 1]).max() <= lim.speed + 1e-12
    assert np.abs(s[:, 2]).max() <= lim.acceleration + 1e-12


def test_a_move_asked_too_fast_is_slowed_down_not_clipped():
    tr = make_trajectory(SPECS[1])
    assert tr.adjusted and "move_time 1 s" in tr.adjusted[0]
    s = sample_array(tr, np.arange(0.0, 20.0, 1e-3))
    assert s[:, 1].max() == pytest.approx(DEFAULT_LIMITS.speed, rel=1e-3) or \
        np.abs(s[:, 2]).max() == pytest.approx(DEFAULT_LIMITS.acceleration, rel=1e-3)


def test_tack_ends_holding_at_the_target():
    tr = make_trajectory(SPECS[0])
    end = tr.sample(100.0)
    assert (end.angle, end.speed, end.acceleration) == (pytest.approx(math.radians(-30)), 0.0, 0.0)


@pytest.mark.parametrize("spec, message", [
    ({"kind": "warp"}, "trajectory kind must be one of"),
    ({"kind": "tack", "start_deg": 30}, "needs 'end_deg'"),
    ({"kind": "tack", "start_deg": 30, "end_deg": -60}, "beyond the cant limit"),
    ({"kind": "step", "end_deg": 10, "speed": 3}, "unknown key(s) speed"),
    ({"kind": "sine", "amplitude_deg": "big", "period": 2}, "must be a number"),
])
def test_bad_requests_are_refused_with_the_key_named(spec, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        make_trajectory(spec)


def test_sample_clamps_even_a_profile_built_with_wider_limits():
    wide = make_trajectory(SPECS[2], Limits(angle=1.0, speed=1.0, acceleration=1.0))
    wide.limits = Limits(angle=0.1, speed=0.05, acceleration=0.05)
    s = sample_array(wide, np.arange(0.0, 5.0, 1e-3))
    assert np.abs(s).max(axis=0) == pytest.approx([0.1, 0.05, 0.05])


def random_request(rng) -> dict:
    """
    Anything a user might ask, sensible or not.

    Angles to +/-90 deg, times from 1 ms to 100 s, speeds to 500 deg/s.
    """
    kind = rng.choice(["step", "quintic", "tack", "ramp", "sine"])
    angle = lambda: float(rng.uniform(-90, 90))          # noqa: E731
    span = lambda: float(10 ** rng.uniform(-3, 2))       # noqa: E731
    if kind == "sine":
        return {"kind": kind, "offset_deg": angle() / 3, "amplitude_deg": angle() / 2,
                "period": span(),
                "start_time": float(rng.uniform(0, 2))}
    spec = {"kind": kind, "start_deg": angle(), "end_deg": angle(),
            "start_time": float(rng.uniform(0, 2))}
    if kind in ("quintic", "tack"):
        spec["move_time"] = span()
    if kind == "ramp":
        spec["speed_deg_s"] = float(rng.uniform(0.1, 500))
    return spec


@pytest.mark.slow                  # thousands of random profiles, ~11 s
def test_whatever_is_asked_the_profile_is_refused_or_within_every_limit_without_clamping():
    """
    The clamp in `sample` is the last guard.

    A built profile must never need it: its raw q_d, q_dot_d, q_ddot_d are within the cant, speed
    and acceleration limits themselves.
    """
    rng = np.random.default_rng(7)
    lim, built, refused = DEFAULT_LIMITS, 0, 0
    for _ in range(300):
        spec = random_request(rng)
        try:
            tr = make_trajectory(spec)
        except ValueError as exc:
            assert "cant limit" in str(exc), (spec, exc)      # the only reason to refuse these
            refused += 1
            continue
        built += 1
        raw = np.array([tr._raw(t) for t in np.arange(0.0, 60.0, 2e-3)])
        assert np.abs(raw[:, 0]).max() <= lim.angle * (1 + 1e-9), spec
        assert np.abs(raw[:, 1]).max() <= lim.speed * (1 + 1e-6), spec
        assert np.abs(raw[:, 2]).max() <= lim.acceleration * (1 + 1e-6), spec
    assert built > 50 and refused > 50                          # both branches really exercised
