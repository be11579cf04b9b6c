"""
What a hydraulic engineer looks at first: the valve command's chatter and limit cycles.

- ``valve_chatter_V``: the RMS of the step-to-step change of the valve command over the
  run [V]. Sensor noise that goes straight through the inner torque loop, and a loop that
  bangs the valve between its stops, both show here while the RMS tracking error can look
  good (the heavy keel filters them out of the angle).
- the limit-cycle detector: the dominant oscillation of the tracking error over the last
  `LIMIT_CYCLE_WINDOW_S` of the run. A limit cycle is declared when one spectral line above
  `LIMIT_CYCLE_MIN_FREQUENCY_HZ` (above the outer loop's and the observer's bandwidths, where
  the tracking residual lives), a local maximum of the spectrum, holds at least half the
  power above that frequency, its amplitude is at least `LIMIT_CYCLE_MIN_AMPLITUDE_RAD`, at
  least four of its periods are in the window, and it is sustained (the second half of the window
  holds at least `LIMIT_CYCLE_SUSTAIN` of the first half's amplitude, so a decaying
  transient is not one). Broadband sensor noise spreads its power and is not one either.

Used alike by `closed_loop.metrics` (from the per-step log) and `batch.figures` (from the
kernel's tail of the tracking error), so the two agree exactly.
"""
from __future__ import annotations

import math

import numpy as np

LIMIT_CYCLE_WINDOW_S = 2.0            # s: the tail of the run the detector looks at
# Hz: below this, tracking residuals (outer loop ~1 Hz, observer ~4 Hz: noise-driven wander of
# ~10 urad at 1 Hz on `nominal`), not a limit cycle
LIMIT_CYCLE_MIN_FREQUENCY_HZ = 3.0
LIMIT_CYCLE_MIN_AMPLITUDE_RAD = 1e-5  # rad: 10 urad, 35 um at a 3.5 m bulb arm
LIMIT_CYCLE_POWER_FRACTION = 0.5      # of the power above the minimum frequency, in one line
LIMIT_CYCLE_SUSTAIN = 0.7             # second-half amplitude / first-half amplitude


def valve_chatter(volts: np.ndarray) -> float:
    """Return the RMS step-to-step change of a valve command [V] over the steps that have it."""
    d = np.diff(np.asarray(volts, dtype=float))
    d = d[np.isfinite(d)]
    return float(math.sqrt(np.mean(d * d))) if d.size else float("nan")


def window_steps(control_period: float, steps: int) -> int:
    """Return how many of the last steps the limit-cycle detector looks at."""
    return max(1, min(steps, int(round(LIMIT_CYCLE_WINDOW_S / control_period))))


def _line(x: np.ndarray, dt: float) -> tuple[float, float, float]:
    """Return (frequency [Hz], amplitude, power fraction) of the dominant line above the floor."""
    t = np.arange(x.size) * dt
    x = x - np.polyval(np.polyfit(t, x, 2), t)                 # the slow residual off
    w = np.hanning(x.size)
    spectrum = np.fft.rfft(x * w)
    f = np.fft.rfftfreq(x.size, dt)
    power = np.abs(spectrum) ** 2
    peak = np.zeros(power.size, dtype=bool)             # local maxima: a line, not a skirt
    peak[1:-1] = (power[1:-1] >= power[:-2]) & (power[1:-1] >= power[2:])
    above = f >= LIMIT_CYCLE_MIN_FREQUENCY_HZ
    total = float(power[above].sum())
    if total <= 0.0 or not (peak & above).any():
        return 0.0, 0.0, 0.0
    k = int(np.argmax(np.where(peak & above, power, -1.0)))
    amplitude = 2.0 * float(np.abs(spectrum[k])) / float(w.sum())   # Hann-corrected peak
    return float(f[k]), amplitude, float(power[max(k - 2, 0):k + 3].sum()) / total


def limit_cycle(error: np.ndarray, control_period: float) -> tuple[float | None, float | None]:
    """
    Return (amplitude [rad], frequency [Hz]) of a limit cycle in the tail `error`, or (None, None).

    `error` holds the tracking error of the last `window_steps` steps (NaN where a step is
    missing: filled by linear interpolation).
    """
    x = np.asarray(error, dtype=float)
    good = np.isfinite(x)
    if good.sum() < 16:
        return None, None
    if not good.all():
        idx = np.arange(x.size)
        x = np.interp(idx, idx[good], x[good])
    frequency, amplitude, fraction = _line(x, control_period)
    if (amplitude < LIMIT_CYCLE_MIN_AMPLITUDE_RAD or fraction < LIMIT_CYCLE_POWER_FRACTION
            or frequency * x.size * control_period < 4.0):     # fewer than 4 periods seen
        return None, None
    half = x.size // 2
    first = _line(x[:half], control_period)
    second = _line(x[half:], control_period)
    if second[1] < LIMIT_CYCLE_SUSTAIN * first[1]:
        return None, None                                      # decaying: a transient
    return amplitude, frequency
