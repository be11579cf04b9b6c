"""
Build an observer of either kind from a scenario, and feed it one measurement.

The offline closed loop and the observer nodes both use these, so a DDS run and
`hydro sim` run the same observer with the same design.
"""
from __future__ import annotations

from typing import Callable

import math
from dataclasses import dataclass

from hydro_plant import bilinear
from hydro_plant.parameters import PlantParameters
from hydro_plant.scenario import Scenario

from .bilinear_observer import BilinearObserver, BilinearObserverConfig
from .estimate import Estimate
from .nec_observer import NECObserver, NECObserverConfig
from .protocol import Observer, Reading


def _nec(p: PlantParameters, common: dict, torque_noise: float,
         known_bias: bool) -> NECObserver:
    return NECObserver(NECObserverConfig(nominal_inertia=p.inertia, torque_noise=torque_noise,
                                         known_bias=known_bias, **common))


def _bilinear(p: PlantParameters, common: dict, torque_noise: float,
              known_bias: bool) -> BilinearObserver:
    """Return the bilinear observer (its own model holds gravity: no known bias)."""
    return BilinearObserver(bilinear.analytic(p), BilinearObserverConfig(
        inertia=p.inertia, displacement=p.displacement, torque_noise=torque_noise,
        pressure_noise=math.sqrt(2.0) * max(p.pressure_noise, 1.0), **common))


BUILDERS: dict[str, Callable[..., Observer]] = {"nec": _nec, "bilinear": _bilinear}
OBSERVERS = tuple(BUILDERS)


def make_observer(kind: str, axis: "AxisView", **overrides) -> Observer:
    """
    Make the observer `kind` (nec | bilinear) of one axis.

    It is built from the axis's nominal drive and the scenario's observer section; `overrides`
    replace entries of that section (design, observer_bandwidth, ...).
    """
    if kind not in BUILDERS:
        raise ValueError(f"observer must be one of {', '.join(OBSERVERS)}, got {kind!r}")
    p = axis.nominal
    o = {**axis.observer, **overrides}
    common = dict(control_period=axis.control_period, design=o["design"],
                  observer_bandwidth=o["observer_bandwidth"], measure_speed=o["measure_speed"],
                  angle_noise=max(p.angle_noise, p.angle_resolution / math.sqrt(12)),
                  speed_noise=max(p.speed_noise, p.speed_resolution / math.sqrt(12)),
                  disturbance_intensity=o["disturbance_intensity"])
    torque_noise = p.displacement * math.sqrt(2.0) * max(p.pressure_noise, 1.0)
    return BUILDERS[kind](p, common, torque_noise, bool(o["known_bias"]))


def takes_known_bias(kind: str, scenario: Scenario) -> bool:
    """Return whether observers `kind` of a scenario take the nominal bias torque and heel."""
    return kind == "nec" and bool(scenario.observer["known_bias"])


@dataclass(frozen=True)
class AxisView:
    """
    One joint of a system seen as a one-axis design problem.

    Its drive as the mechanics give it to that axis's observer (the keel: its own set; a crane
    joint: inertia M0_j and no gravity of its own, everything else in n_j), with the scenario's
    observer and controller sections.
    """

    name: str
    nominal: PlantParameters
    observer: dict
    controller: dict
    control_period: float


def axis_views(scenario: Scenario) -> list[AxisView]:
    """Every joint of a scenario, in joint order."""
    mech = scenario.nominal.mechanics
    return [AxisView(name=j.name, nominal=mech.axis_drive(j.drive, float(m)),
                     observer=scenario.observer,
                     controller=scenario.controller, control_period=scenario.control_period)
            for j, m in zip(scenario.nominal.joints, scenario.nominal_inertias)]


def make_observers(kind: str, scenario: Scenario, **overrides) -> list[Observer]:
    """
    One observer `kind` per joint (decentralised, eq. 22-24).

    `overrides` as in `make_observer`.
    """
    return [make_observer(kind, view, **overrides) for view in axis_views(scenario)]


def observe(observer: Observer, m: Reading, previous_volts: float) -> Estimate:
    """
    Feed one reading to an observer of any kind (`Observer.update`).

    A reading that is not finite is not used, the observer coasts on its model for the step.
    """
    return observer.update(m, previous_volts)
