"""Statistics of a set of episodes, and the number formats of the report.

A statistic is computed from column sums (``stat(sums, n_episodes)``), so that the same function
gives the value on a log and on its bootstrap resamples (``bootstrap_ci``: a percentile bootstrap
over the episodes of one run, in the spirit of rliable, with a fixed random state).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import pandas as pd

from replication.plotting import PAPER_BLOCK, episode_count

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
CI_LEVEL = 0.95
Stat = Callable[[dict, int], "np.ndarray | float"]
"""A statistic of a set of episodes, computed from column sums: ``stat(sums, n_episodes)``."""


def ratio_stat(sums: dict, n: int):
    """Ta/T."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(sums["T"] > 0, sums["Ta"] / np.maximum(sums["T"], 1e-300), np.nan)


def per_1000(col: str) -> Stat:
    """Sum of ``col`` per 1,000 episodes."""
    return lambda sums, n: sums[col] * PAPER_BLOCK / n


def mean_of(col: str) -> Stat:
    return lambda sums, n: sums[col] / n


STAT_COLUMNS = ("T", "Ta", "Tr", "lured")


def stat_of(log: pd.DataFrame, stat: Stat) -> float:
    """The statistic on all episodes of ``log``."""
    return float(stat({c: float(log[c].sum()) for c in STAT_COLUMNS}, episode_count(log)))


def bootstrap_ci(log: pd.DataFrame, stat: Stat, resamples: int = BOOTSTRAP_RESAMPLES,
                 seed: int = BOOTSTRAP_SEED, level: float = CI_LEVEL) -> tuple[float, float]:
    """Percentile bootstrap interval of ``stat`` over the rows (episodes) of ``log``.

    Episodes are drawn with replacement ``resamples`` times; the random state is fixed (``seed``),
    so the interval is the same on every build. A compact log (rows of 100 episodes) has no
    episodes to draw: its interval is NaN."""
    n = len(log)
    if n == 0 or "episodes" in log:
        return (np.nan, np.nan)
    idx = np.random.default_rng(seed).integers(0, n, (resamples, n))
    sums = {c: log[c].to_numpy(float)[idx].sum(axis=1) for c in STAT_COLUMNS}
    return percentile_interval(np.asarray(stat(sums, n), float), level)


def percentile_interval(values: np.ndarray, level: float = CI_LEVEL) -> tuple[float, float]:
    """The central ``level`` interval of bootstrap ``values`` (NaN ones left out); NaN, NaN if all are NaN."""
    if np.all(np.isnan(values)):
        return (np.nan, np.nan)
    lo, hi = np.nanquantile(values, [(1 - level) / 2, 1 - (1 - level) / 2])
    return float(lo), float(hi)


def ratio(log: pd.DataFrame) -> float:
    """Summed Ta over summed T of a set of episodes (NaN without interceptions)."""
    return stat_of(log, ratio_stat)


def slope(s: pd.Series) -> float:
    """Least-squares slope of a block series, per block (the rules use its sign only)."""
    s = s.dropna()
    if len(s) < 2:
        return np.nan
    return float(np.polyfit(np.arange(len(s), dtype=float), s.to_numpy(float), 1)[0])


def strictly(values, direction: str) -> bool:
    d = np.diff(np.asarray(values, float))
    return bool(np.all(d < 0)) if direction == "down" else bool(np.all(d > 0))


def fmt(v: float, digits: int = 0) -> str:
    """A number with thousands separators and ``digits`` decimals; "n/a" for None or NaN."""
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "n/a"
    return f"{v:,.{digits}f}"


def margin_cell(a) -> str:
    """A part's margin (aggregate.PartAcrossSeeds.margin, in half-widths of its interval) as a
    table cell, signed; "(indicator)" for a part without a number."""
    m = a.margin
    return "(indicator)" if m is None else f"{m:+.1f}"


def stat_digits(values) -> int:
    """Decimals for one row of statistics: none when every value is whole or at least 100 in size
    (counts, episodes, ranks), else 3 (shares, correlations, indicator means)."""
    vs = [float(v) for v in values if v is not None and not np.isnan(v)]
    return 0 if all(v.is_integer() or abs(v) >= 100 for v in vs) else 3


def number(v: float) -> str:
    """Counts with thousands separators, small values with three significant digits."""
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "n/a"
    return f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3g}"
