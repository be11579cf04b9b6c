"""Both observers implement the one `Observer` interface: same calls, their own numbers."""
import dataclasses
import math

import numpy as np
import pytest

from hydro_observer.estimate import Estimate
from hydro_observer.factory import OBSERVERS, axis_views, make_observer, observe
from hydro_observer.protocol import Observer, ObserverState
from hydro_plant.plant import HydrostaticPlant
from hydro_plant.scenario import resolve

SCENARIO = resolve("impact")
AXIS = axis_views(SCENARIO)[0]      # the keel's one joint


@dataclasses.dataclass(frozen=True)
class Reading:
    angle: float
    speed: float
    motor_torque: float
    load_pressure: float


def readings(steps: int, volts: float = 1.5) -> list[Reading]:
    """Return the truth plant's measurements under a constant valve voltage [V]."""
    plant = HydrostaticPlant.for_scenario(SCENARIO)
    out = []
    for _ in range(steps):
        m = plant.measure()[0]
        out.append(Reading(m.angle, m.speed, m.motor_torque, m.load_pressure))
        plant.step(volts)
    return out


@pytest.mark.parametrize("kind", OBSERVERS)
def test_every_kind_implements_the_observer_protocol(kind):
    obs = make_observer(kind, AXIS)
    assert isinstance(obs, Observer) and obs.name == kind
    assert not obs.initialised
    est = obs.update(readings(1)[0], 0.0)
    assert obs.initialised and isinstance(est, Estimate) and obs.latest == est
    assert np.all(obs.poles.real < 0)


def run(kind: str, ms: list[Reading], volts: float = 1.5) -> Observer:
    """Return a new observer of `kind` after the readings `ms` (`volts` [V] over each period)."""
    obs = make_observer(kind, AXIS)
    for m in ms:
        obs.update(m, volts)
    return obs


@pytest.mark.parametrize("kind", OBSERVERS)
def test_a_state_copied_into_a_redesigned_observer_continues_bit_for_bit(kind):
    """What the observer node does on a parameter change: the held measurement goes along too."""
    ms = readings(400)
    a, b = run(kind, ms[:200]), make_observer(kind, AXIS)
    b.set_state(a.get_state())
    assert b.initialised
    for m in ms[200:]:
        assert a.update(m, 1.5) == b.update(m, 1.5)
    # the estimator vector alone is not enough: without the held measurement the next step differs
    c, d = run(kind, ms[:200]), make_observer(kind, AXIS)
    d.set_state(ObserverState(kind, c.get_state().x, d.get_state().held))
    assert c.update(ms[200], 1.5) != d.update(ms[200], 1.5)


@pytest.mark.parametrize("kind", OBSERVERS)
def test_a_reading_that_is_not_finite_is_a_coast(kind):
    ms = readings(60)
    a, b = run(kind, ms[:50]), run(kind, ms[:50])
    for field in ("angle", "speed", "motor_torque", "load_pressure"):   # any, whatever the kind
        broken = dataclasses.replace(ms[50], **{field: math.nan})
        assert observe(a, broken, 1.5) == b.coast(1.5), field
    assert all(map(math.isfinite, (a.latest.angle, a.latest.speed, a.latest.disturbance)))


@pytest.mark.parametrize("kind", OBSERVERS)
def test_handover_starts_from_the_other_observers_estimate(kind):
    obs = run(kind, readings(100))
    other = Estimate(angle=0.2, speed=0.01, disturbance=4.0e4)
    obs.handover(other)
    assert obs.latest.angle == other.angle and obs.latest.speed == other.speed
    assert obs.latest.disturbance == pytest.approx(other.disturbance, rel=1e-9)


def test_a_state_of_another_kind_is_refused():
    nec, bil = make_observer("nec", AXIS), make_observer("bilinear", AXIS)
    nec.update(readings(1)[0], 0.0)
    with pytest.raises(ValueError, match="a nec observer's state cannot be given to a bilinear"):
        bil.set_state(nec.get_state())
    with pytest.raises(ValueError, match="observer must be one of nec, bilinear"):
        make_observer("psychic", AXIS)


@pytest.mark.parametrize("kind", OBSERVERS)
def test_update_into_is_update_to_the_last_bit(kind):
    """The nodes' step on floats (no Reading, no Estimate) gives what `update` gives."""
    ms = readings(300)
    a, b = make_observer(kind, AXIS), make_observer(kind, AXIS)
    row = np.empty(3)
    for k, m in enumerate(ms):
        volts = 1.5 * math.sin(0.01 * k)
        est = a.update(m, volts)
        b.update_into(m.angle, m.speed, m.motor_torque, m.load_pressure, 0.0, volts, row)
        assert row.tolist() == [est.angle, est.speed, est.disturbance], k
    assert a.get_state().x.tolist() == b.get_state().x.tolist()
