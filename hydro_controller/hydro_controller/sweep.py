"""
The robustness sweep: one scenario, its truth factors varied, every controller compared.

The paper's robustness claim (§4, Fig. 4) is that NEC tracks a plant that differs from
its nominal model where exact linearisation, which relies on that model, does not. A
sweep tests it over whole ranges of payload, friction, ... instead of at one point:
Monte-Carlo samples (uniform in each range, seeded) or a full grid, each run to the end
of the scenario by the compiled closed loop (`batch`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from hydro_plant.scenario import SECTIONS, Scenario

from . import batch
from .pressure_limits import FIGURES as PRESSURE_LIMITS


def parse_range(text: str, table: dict = SECTIONS["truth"]) -> tuple[str, float, float]:
    """
    'payload_factor=0.6:1.6' -> ('payload_factor', 0.6, 1.6); ValueError naming the problem.

    `table` is the scenario truth section's schema (`scenario.SECTIONS["truth"]`).
    """
    variable = tuple(k for k, spec in table.items() if spec[0] is float)
    name, sep, span = text.partition("=")
    lo_text, sep2, hi_text = span.partition(":")
    if not sep or not sep2:
        raise ValueError(f"--vary takes NAME=LOW:HIGH (e.g. payload_factor=0.6:1.6), got {text!r}")
    if name not in variable:
        raise ValueError(f"cannot vary {name!r}; the truth factors are {', '.join(variable)}")
    try:
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        raise ValueError(f"--vary {text!r}: LOW and HIGH must be numbers") from None
    _, _, low, high = table[name]
    if not (low <= lo <= hi <= high):
        raise ValueError(f"--vary {text!r}: need {low:g} <= LOW <= HIGH <= {high:g}")
    return name, lo, hi


@dataclass
class SweepResult:
    scenario: str
    names: list[str]                     # varied factors
    factors: np.ndarray                  # (samples, len(names))
    figures: dict[str, list[dict]]       # controller -> per-sample figures (batch.FIGURES)
    method: str = "monte-carlo"
    seed: int | None = None
    extra: dict = field(default_factory=dict)
    rms_figure: str = "rms_error_rad"    # what is summarised: the tracking error, or for an arm
    peak_figure: str = "max_error_rad"   # the end point's eq. 59 error (rms/max_position_error_m)

    def column(self, controller: str, figure: str) -> np.ndarray:
        return np.array([np.nan if f[figure] is None else f[figure]
                         for f in self.figures[controller]])

    def against_best(self, controller: str, others: tuple[str, ...]) -> dict | None:
        """
        Return `controller`'s RMS figure over the best of `others` in each sample, summarised.

        Median, 95th percentile, worst and the count of samples where it is below 1; None when
        the law or none of the others was run.
        """
        present = [o for o in others if o in self.figures]
        if controller not in self.figures or not present:
            return None
        best = np.min([self.column(o, self.rms_figure) for o in present], axis=0)
        ratio = self.column(controller, self.rms_figure) / best
        return {"against": present, "median": float(np.median(ratio)),
                "p95": float(np.percentile(ratio, 95)), "worst": float(ratio.max()),
                "better_in": int(np.sum(ratio < 1.0)), "samples": int(ratio.size)}

    def axis_column(self, controller: str, figure: str) -> np.ndarray:
        """Per sample, the largest of a per-joint figure over the joints (NaN: none has it)."""
        out = []
        for f in self.figures[controller]:
            values = [a[figure] for a in f["axes"].values() if a.get(figure) is not None]
            out.append(max(values) if values else np.nan)
        return np.array(out, dtype=float)

    def summary(self) -> dict:
        """
        Per controller: median, 95th percentile and worst of the RMS and max tracking error.

        And of the valve (the worst joint of each sample): saturation fraction, chatter [V], and
        how many samples end in a limit cycle (`valve_figures`); of the pressure limits
        (`pressure_limits`, the worst joint): the spread of each share of the steps and in how
        many samples it is not zero.
        """
        spread = lambda v: {"median": float(np.median(v)),  # noqa: E731
                            "p95": float(np.percentile(v, 95)), "worst": float(np.max(v))}
        out = {}
        for c in self.figures:
            rms, peak = self.column(c, self.rms_figure), self.column(c, self.peak_figure)
            cycles = np.isfinite(self.axis_column(c, "limit_cycle_amplitude_rad"))
            out[c] = {self.rms_figure: spread(rms),
                      self.peak_figure: {"median": float(np.median(peak)),
                                         "worst": float(peak.max())},
                      "valve_saturation_fraction": spread(
                          self.axis_column(c, "valve_saturation_fraction")),
                      "valve_chatter_V": spread(self.axis_column(c, "valve_chatter_V")),
                      "limit_cycle_samples": int(cycles.sum()),
                      **{f: {**spread(v), "samples": int(np.sum(v > 0))} for f, v in (
                          (f, self.axis_column(c, f)) for f in PRESSURE_LIMITS)}}
        return out


def samples(ranges: list[tuple[str, float, float]], count: int, seed: int,
            grid: bool = False) -> np.ndarray:
    """(n, len(ranges)) factor values: `count` uniform samples, or a grid of `count` per factor."""
    if grid:
        axes = [np.linspace(lo, hi, count) for _, lo, hi in ranges]
        return np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")], axis=1)
    rng = np.random.default_rng(seed)
    lo = np.array([r[1] for r in ranges])
    hi = np.array([r[2] for r in ranges])
    return lo + (hi - lo) * rng.random((count, len(ranges)))


def plan(ranges: list[tuple[str, float, float]], count: int, seed: int,
         grid: bool) -> tuple[list[str], np.ndarray]:
    """Return the factor names and the factor values (n, k) of the sweep's samples."""
    names = [r[0] for r in ranges]
    if len(set(names)) != len(names):
        raise ValueError("each factor may be varied once")
    return names, samples(ranges, count, seed, grid)


def variants(scenario: Scenario, names: list[str], rows) -> list[Scenario]:
    """Return the scenario with each row of factor values as its truth factors."""
    return [scenario.with_truth(**dict(zip(names, map(float, row)))) for row in rows]


Todo = dict[str, list[int]]                   # law -> the sample indices still to run
OnResult = Callable[[str, int, dict], None]   # (law, sample index, figures)


def run_local(scenario: Scenario, names: list[str], factors: np.ndarray, todo: Todo,
              on_result: OnResult, threads: int | None = None) -> None:
    """Run the samples of `todo` in this process's threads, each result to `on_result`."""
    for law, indices in todo.items():
        def each(k: int, fig: dict, law: str = law, indices: list[int] = indices) -> None:
            on_result(law, indices[k], fig)
        batch.run_many(variants(scenario, names, factors[indices]), law, threads=threads,
                       on_result=each)


def assemble(scenario: Scenario, names: list[str], factors: np.ndarray,
             figures: dict[str, dict[int, dict]], grid: bool, seed: int) -> SweepResult:
    """
    Return the sweep's result from every law's figures by sample index.

    ValueError when a sample is missing.
    """
    for law, by_index in figures.items():
        missing = len(factors) - len(set(by_index) & set(range(len(factors))))
        if missing:
            raise ValueError(f"{law}: {missing} of {len(factors)} samples have no figures")
    several = scenario.axes > 1           # the crane: the end point's eq. 59 error
    return SweepResult(scenario=scenario.name, names=names, factors=factors,
                       figures={law: [by_index[i] for i in range(len(factors))]
                                for law, by_index in figures.items()},
                       method="grid" if grid else "monte-carlo", seed=None if grid else seed,
                       rms_figure=batch.rms_figure(scenario),
                       peak_figure="max_position_error_m" if several else "max_error_rad")


def run(scenario: Scenario, ranges: list[tuple[str, float, float]], count: int = 256,
        seed: int = 1,
        controllers: tuple[str, ...] = ("nec", "exact_linearization"), grid: bool = False,
        progress: Callable[[int, int], None] | None = None,
        threads: int | None = None) -> SweepResult:
    """Run every controller on every sample of the truth factors on the compiled loop (`batch`)."""
    names, factors = plan(ranges, count, seed, grid)
    total = len(factors) * len(controllers)
    figures: dict[str, dict[int, dict]] = {c: {} for c in controllers}

    def keep(law: str, i: int, fig: dict) -> None:
        figures[law][i] = fig
        if progress is not None:
            progress(sum(map(len, figures.values())), total)

    run_local(scenario, names, factors, {c: list(range(len(factors))) for c in controllers},
              keep, threads=threads)
    return assemble(scenario, names, factors, figures, grid, seed)
