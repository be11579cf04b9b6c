"""
The sea as the keel meets it (docs/sea.md): a JONSWAP wave record and the packed sea.

`pack` turns a scenario's validated ``sea:`` section and the keel's hydrodynamics (a drive set's
`parameters.HYDRODYNAMICS`) into the array the compiled plant takes (`dynamics.sea_torque`):
row 0 the scalars, then one row per wave component. The waves are a seeded sum of sinusoids
(random phases, one random frequency inside each of `components` equal bands) whose amplitudes
``a_i = sqrt(2 S(w_i) dw)`` follow the JONSWAP spectrum of DNV-RP-C205 §3.5.5, scaled so that
``4 sqrt(sum a_i^2 / 2)`` is the asked significant height exactly.
"""
from __future__ import annotations

from typing import Any

import math

import numpy as np
from numba import njit

from . import dynamics as dyn
from .parameters import PlantParameters

KNOT = 1852.0 / 3600.0       # m/s per knot
# the band the components cover, as multiples of the peak frequency: below 0.4 w_p JONSWAP
# holds < 1e-10 of m0; above 4 w_p, about 0.2 % (the omega^-5 tail)
BAND = (0.4, 4.0)


def jonswap(omega: np.ndarray, significant_height: float, peak_period: float,
            gamma: float = 3.3) -> np.ndarray:
    """
    Return the JONSWAP spectral density S(omega) [m^2 s/rad] (DNV-RP-C205 eq. 3.5.5).

    ``S = A_g 5/16 Hs^2 w_p^4 w^-5 exp(-5/4 (w/w_p)^-4) gamma^exp(-(w - w_p)^2 / (2 s^2 w_p^2))``
    with s = 0.07 (w <= w_p) or 0.09 and A_g = 1 - 0.287 ln(gamma).
    """
    w = np.asarray(omega, dtype=float)
    wp = 2.0 * math.pi / peak_period
    sigma = np.where(w <= wp, 0.07, 0.09)
    pierson_moskowitz = (5.0 / 16.0 * significant_height ** 2 * wp ** 4 * w ** -5.0
                         * np.exp(-1.25 * (w / wp) ** -4.0))
    peak = gamma ** np.exp(-(w - wp) ** 2 / (2.0 * sigma ** 2 * wp ** 2))
    return (1.0 - 0.287 * math.log(gamma)) * pierson_moskowitz * peak


def wave_components(significant_height: float, peak_period: float, gamma: float,
                    components: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (amplitudes a_i [m], frequencies w_i [rad/s], phases eps_i [rad]) of the waves.

    Seeded: the same seed gives the same sea. The amplitudes are scaled so that the record's
    m0 = sum a_i^2 / 2 is Hs^2 / 16 (what the band leaves out of the spectrum is put back in
    proportion).
    """
    rng = np.random.default_rng(seed)
    wp = 2.0 * math.pi / peak_period
    low, high = BAND[0] * wp, BAND[1] * wp
    dw = (high - low) / components
    omega = low + (np.arange(components) + rng.uniform(0.0, 1.0, components)) * dw
    phase = rng.uniform(0.0, 2.0 * math.pi, components)
    amplitude = np.sqrt(2.0 * jonswap(omega, significant_height, peak_period, gamma) * dw)
    m0 = 0.5 * float(np.sum(amplitude ** 2))
    if m0 > 0.0:
        amplitude *= significant_height / (4.0 * math.sqrt(m0))
    return amplitude, omega, phase


def pack(sea: dict | None, drive: PlantParameters) -> np.ndarray:
    """
    Return the packed sea of a validated ``sea:`` section (SI, see `scenario`) for a keel.

    No section: the empty sea (`dynamics.no_sea`), which leaves the plant as it was without
    one. ``sea`` keys: boat_speed [m/s], leeway [rad], leeway_heel [rad], and ``waves`` with
    significant_height [m], peak_period [s], direction [rad], peak_enhancement, components,
    seed.
    """
    if sea is None:
        return dyn.no_sea()
    if not drive.has_hydrodynamics:
        raise ValueError(f"parameter set {drive.name!r} has no keel hydrodynamics (fin_area, "
                         "...): the sea needs them")
    p: Any = drive                      # every HYDRODYNAMICS value is set (has_hydrodynamics)
    waves = sea["waves"]
    rows = 1 + (waves["components"] if waves["significant_height"] > 0.0 else 0)
    out = np.zeros((rows, dyn.SEA_COLUMNS))
    h = out[0]
    h[dyn.SEA_SPEED] = sea["boat_speed"]
    h[dyn.SEA_LEEWAY] = sea["leeway"]
    h[dyn.SEA_LEEWAY_HEEL] = sea["leeway_heel"]
    h[dyn.SEA_FIN_LIFT] = 0.5 * p.water_density * p.fin_area * p.fin_lift_slope \
        * p.fin_centre_of_effort
    h[dyn.SEA_FIN_ARM] = p.fin_centre_of_effort
    h[dyn.SEA_BULB_LIFT] = 0.5 * p.water_density * p.bulb_lift_area * p.bulb_lift_slope \
        * p.bulb_arm
    h[dyn.SEA_BULB_ARM] = p.bulb_arm
    h[dyn.SEA_BULB_INERTIA] = p.water_density * p.bulb_volume \
        * (1.0 + p.bulb_added_mass_coefficient) * p.bulb_arm
    h[dyn.SEA_PIVOT_DEPTH] = p.pivot_depth
    if rows > 1:
        a, w, eps = wave_components(waves["significant_height"], waves["peak_period"],
                                    waves["peak_enhancement"], waves["components"],
                                    waves["seed"])
        k = w * w / p.gravity                                   # deep water: k = w^2 / g
        beta = waves["direction"]
        c = out[1:]
        c[:, dyn.WAVE_AMPLITUDE] = a
        c[:, dyn.WAVE_LATERAL] = a * math.sin(beta)
        c[:, dyn.WAVE_FREQUENCY] = w
        c[:, dyn.WAVE_NUMBER] = k
        c[:, dyn.WAVE_ENCOUNTER] = w - k * sea["boat_speed"] * math.cos(beta)
        c[:, dyn.WAVE_PHASE] = eps
    return np.ascontiguousarray(out)


@njit(cache=True)
def wave_elevation(t: float, sea: np.ndarray, encountered: bool = True) -> float:
    """
    Return the wave elevation at the boat [m]: ``sum a_i cos(w_e,i t + eps_i)``.

    ``encountered=False``: at a point fixed in the earth (frequencies w_i, not w_e,i).
    """
    eta = 0.0
    for i in range(1, sea.shape[0]):
        w = sea[i, dyn.WAVE_ENCOUNTER] if encountered else sea[i, dyn.WAVE_FREQUENCY]
        eta += sea[i, dyn.WAVE_AMPLITUDE] * math.cos(w * t + sea[i, dyn.WAVE_PHASE])
    return eta
