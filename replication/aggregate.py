"""Verdicts across seeds (paper/aggregation.md): a part of a claim's rule holds across seeds if
its mean passes the threshold and it holds in at least 60% of the seeds; it is within noise if the
95% bootstrap interval of its mean contains a threshold.

A part at one seed is a ``PartValue``: whether it holds, and the number it compares (with its
bounds), or only the indicator for parts without a number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SEED_SHARE = 0.6
CONFIDENCE = 0.95
RESAMPLES = 10_000
RANDOM_STATE = 0
# Per claim: the partly rule, as a function of the parts' holding (a tuple of bools)
exactly_one = lambda h: sum(h) == 1  # noqa: E731
PARTLY = {
    "M1": lambda h: h[2] and not all(h), "M2": exactly_one, "M3": exactly_one, "M4": lambda h: False,
    "M5": lambda h: False, "M6": lambda h: h[0] and not h[1], "M7": exactly_one, "C1": exactly_one,
    "C2": lambda h: h[0] and not all(h), "C3": exactly_one, "C4": exactly_one, "C5": exactly_one, "L1": exactly_one,
    "L2": exactly_one, "L3": exactly_one, "S1": exactly_one, "S2": lambda h: h[0] and not h[1], "S3": exactly_one,
    "S4": lambda h: False,
}


def in_half_widths(signed: float, ci: tuple[float, float]) -> float:
    """A signed distance from a threshold (positive on the side where the part holds) in half-widths
    of the interval ``ci`` (paper/mechanism.md, step 5); +-inf where the interval is a point, 0 at
    the threshold."""
    half = (ci[1] - ci[0]) / 2
    return signed / half if half > 0 else math.copysign(math.inf, signed) if signed else 0.0


@dataclass(frozen=True)
class PartValue:
    """One part of a claim's rule at one seed."""

    holds: bool | None
    value: float | None = None
    """The part's statistic; None for a part without a number (its indicator is used)."""
    low: float = -math.inf
    """The part holds for low <= value <= high (strict bounds are given by ``strict``)."""
    high: float = math.inf
    strict: bool = False


@dataclass(frozen=True)
class PartAcrossSeeds:
    values: tuple[float, ...]
    mean: float
    ci: tuple[float, float]
    n_hold: int
    n: int
    holds: bool
    within_noise: bool
    low: float = -math.inf
    """The part's bounds (its statistic holds for low <= mean <= high), as in ``PartValue``."""
    high: float = math.inf
    indicator: bool = False

    @property
    def margin(self) -> float | None:
        """How far the mean lies from the threshold, in half-widths of its 95% interval, positive on
        the side where the part holds (paper/mechanism.md, step 5); None for an indicator part; inf
        where the interval is a point."""
        bounds = [b for b in (self.low, self.high) if math.isfinite(b)]
        if self.indicator or not bounds:
            return None
        inside = self.low <= self.mean <= self.high
        dist = min(abs(self.mean - b) for b in bounds)
        return in_half_widths(dist if inside else -dist, self.ci)

    @property
    def seeds_to_flip(self) -> int:
        """The fewest seeds whose outcome would have to change for the part's holding to change under
        the 60% rule (at least 1)."""
        need = math.ceil(SEED_SHARE * self.n - 1e-9)
        return max(self.n_hold - need + 1, 1) if self.holds else max(need - self.n_hold, 1)

    @property
    def fragile(self) -> bool:
        """|margin| < 1, or one seed's outcome would change the part's holding."""
        m = self.margin
        return (m is not None and abs(m) < 1) or self.seeds_to_flip <= 1


def _passes(v: float, p: PartValue) -> bool:
    if p.strict:
        return p.low < v < p.high
    return p.low <= v <= p.high


def interval(values, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """95% bootstrap interval of the mean over seeds (scipy.stats.bootstrap, BCa; percentile
    where BCa is undefined); a single value or identical values give a point."""
    from scipy.stats import bootstrap

    x = np.asarray(values, float)
    if len(x) < 2 or np.all(x == x[0]):
        return float(x.mean()), float(x.mean())
    for method in ("BCa", "percentile"):
        res = bootstrap((x,), np.mean, confidence_level=confidence, n_resamples=RESAMPLES, method=method,
                        random_state=np.random.default_rng(RANDOM_STATE))
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(lo) and math.isfinite(hi):
            return lo, hi
    return float(x.min()), float(x.max())


def part_across_seeds(parts: list[PartValue]) -> PartAcrossSeeds:
    """One part over its seeds (each seed's ``PartValue``); see the module docstring."""
    if not parts or any(p.holds is None for p in parts):
        raise ValueError("every seed must give the part a result")
    n, n_hold = len(parts), sum(bool(p.holds) for p in parts)
    enough = n_hold >= math.ceil(SEED_SHARE * n - 1e-9)
    if parts[0].value is None:  # an indicator part
        values = tuple(float(bool(p.holds)) for p in parts)
        mean = float(np.mean(values))
        return PartAcrossSeeds(values, mean, interval(values), n_hold, n, holds=enough, within_noise=0 < n_hold < n,
                               indicator=True)
    values = tuple(float(p.value) for p in parts)
    mean = float(np.mean(values))
    lo, hi = interval(values)
    bounds = [b for b in (parts[0].low, parts[0].high) if math.isfinite(b)]
    noise = any(lo <= b <= hi for b in bounds) and lo < hi
    return PartAcrossSeeds(values, mean, (lo, hi), n_hold, n, holds=bool(_passes(mean, parts[0]) and enough),
                           within_noise=noise, low=parts[0].low, high=parts[0].high)


def _verdict_of(claim: str, held: tuple[bool, ...]) -> str:
    if all(held):
        return "reproduced"
    return "partly" if PARTLY[claim](held) else "not reproduced"


def deciding_parts(claim: str, parts: list[PartAcrossSeeds]) -> list[int]:
    """Indices of the parts that decide a claim's verdict: flipping one alone changes it."""
    held = tuple(p.holds for p in parts)
    verdict = _verdict_of(claim, held)
    return [i for i in range(len(parts))
            if _verdict_of(claim, tuple(not h if j == i else h for j, h in enumerate(held))) != verdict]


def claim_verdict(claim: str, parts: list[PartAcrossSeeds]) -> tuple[str, bool]:
    """(verdict, within noise) of a claim from its parts across seeds."""
    verdict = _verdict_of(claim, tuple(p.holds for p in parts))
    return verdict, any(parts[i].within_noise for i in deciding_parts(claim, parts))


def fragile(claim: str, parts: list[PartAcrossSeeds]) -> bool:
    """Whether a claim's verdict is fragile (paper/mechanism.md, step 5): a part that decides it is."""
    return any(parts[i].fragile for i in deciding_parts(claim, parts))
