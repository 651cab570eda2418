"""The headroom study's decision rules (paper/headroom.md), on numbers already read.

Every input is a sequence of per-seed values of one arm (test Tr per 1,000 episodes, or Ta/T).
Pure: no file is read here.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from replication.aggregate import in_half_widths
from replication.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, percentile_interval
from replication.studies.mechanism import rules as mechanism_rules

RATIO = 1.4
"""An arm is "above" another if the ratio of their mean test Tr is at least this..."""
TEST_LEVEL = 0.05
"""...and a one-sided Welch t test on log(1 + Tr) is significant at this level."""
NO_PREFERENCE_SHARE = {nd: 2 / (nd + 2) for nd in range(5)}
"""Ta/T that defenders with no preference between attacking agents give: 2 attackers of N_d + 2."""

READINGS = ("learned luring", "bodies", "moving bodies, another policy")


def welch_greater(a, b) -> float:
    """One-sided p value of Welch's t test that mean log(1 + a) > mean log(1 + b)."""
    la, lb = np.log1p(np.asarray(a, float)), np.log1p(np.asarray(b, float))
    if len(la) < 2 or len(lb) < 2:
        return math.nan
    return float(stats.ttest_ind(la, lb, equal_var=False, alternative="greater").pvalue)


def above(a, b) -> dict:
    """Whether arm ``a`` is above arm ``b``: mean ratio >= RATIO and Welch p < TEST_LEVEL (both needed)."""
    ma, mb = float(np.mean(a)), float(np.mean(b))
    ratio = ma / mb if mb > 0 else math.inf
    p = welch_greater(a, b)
    return {"ratio": ratio, "p": p, "above": bool(ratio >= RATIO and p < TEST_LEVEL)}


def control_readings(full, no_reward, still, none) -> dict:
    """Part 2's readings from the arms' per-seed test Tr: ``full`` (deception reward), ``no_reward``,
    ``still`` and ``none`` (N_d = 0). Returns each comparison and the readings that hold (possibly
    several, possibly none):
    - learned luring: full above no reward, and full above still;
    - bodies: still above none, and full not above still;
    - moving bodies, another policy: no reward above still, and full not above no reward."""
    c = {"full>no_reward": above(full, no_reward), "full>still": above(full, still),
         "still>none": above(still, none), "no_reward>still": above(no_reward, still)}
    holds = []
    if c["full>no_reward"]["above"] and c["full>still"]["above"]:
        holds.append("learned luring")
    if c["still>none"]["above"] and not c["full>still"]["above"]:
        holds.append("bodies")
    if c["no_reward>still"]["above"] and not c["full>no_reward"]["above"]:
        holds.append("moving bodies, another policy")
    return {"comparisons": c, "readings": holds}


def first_deceiver_share(tr: dict[int, float]) -> float:
    """The first deceiver's share of the rise of Tr from N_d = 0 to 3: (Tr1 - Tr0) / (Tr3 - Tr0);
    NaN without a rise (paper/mechanism.md, step 3, part b)."""
    rise = tr[3] - tr[0]
    return (tr[1] - tr[0]) / rise if rise > 0 else math.nan


def seeds_that_flip(arms: dict[str, list[float]], decide) -> list[tuple[str, int]]:
    """(arm, seed index) whose removal alone changes ``decide(**arms)`` (an arm keeps >= 2 seeds)."""
    base = decide(**arms)
    out = []
    for name, values in arms.items():
        for i in range(len(values)):
            if len(values) <= 2:
                continue
            fewer = {**arms, name: [v for k, v in enumerate(values) if k != i]}
            if decide(**fewer) != base:
                out.append((name, i))
    return out


def _shape_holds(per_seed: dict[int, list[float]]) -> list[bool]:
    """Whether each part of the shape criterion holds on seed means (``mechanism_rules.shape_parts``,
    in its order; no interval is needed, so one resample is drawn)."""
    return [p.holds for p in mechanism_rules.shape_parts(per_seed, resamples=1)]


def _shape_runs_that_flip(per_seed: dict[int, list[float]], decide) -> list[tuple[int, int]]:
    """The runs (N_d, seed index) whose leaving out alone changes ``decide(holds)``, where ``holds`` is
    ``_shape_holds`` of the remaining runs; an N_d keeps at least two seeds."""
    arms = {f"nd{nd}": list(v) for nd, v in per_seed.items()}
    return [(int(name[2:]), i) for name, i in
            seeds_that_flip(arms, lambda **a: decide(_shape_holds({int(k[2:]): v for k, v in a.items()})))]


def shape_seeds_to_flip(per_seed: dict[int, list[float]]) -> list[list[tuple[int, int]]]:
    """Part 1: per part of the shape criterion, the runs (N_d, seed index) whose leaving out alone
    changes whether the part holds on seed means; an N_d keeps at least two seeds (paper/headroom.md,
    amendment of 2026-12-22 (b), item 1)."""
    return [_shape_runs_that_flip(per_seed, lambda holds, j=j: holds[j]) for j in range(len(_shape_holds(per_seed)))]


def shape_verdict_seeds_to_flip(per_seed: dict[int, list[float]]) -> list[tuple[int, int]]:
    """Part 1: the runs (N_d, seed index) whose leaving out alone changes whether every part of the
    shape criterion holds on seed means, that is, its verdict (paper/headroom.md, amendment of
    2026-12-25 (d)); an N_d keeps at least two seeds."""
    return _shape_runs_that_flip(per_seed, all)


def share_below_no_preference(ta_share, nd: int) -> dict:
    """Part 3: whether Ta/T over seeds lies below 2 / (N_d + 2) (one-sided t test at TEST_LEVEL), with
    the mean and its 95% t interval."""
    x = np.asarray(ta_share, float)
    ref = NO_PREFERENCE_SHARE[nd]
    res = stats.ttest_1samp(x, ref, alternative="less")
    half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return {"mean": float(x.mean()), "ci": (float(x.mean() - half), float(x.mean() + half)), "no_preference": ref,
            "p": float(res.pvalue), "below": bool(res.pvalue < TEST_LEVEL)}



def ratio_interval(a, b, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """95% percentile bootstrap interval of mean(a) / mean(b), each arm's seeds resampled on their own."""
    rng = np.random.default_rng(seed)
    a, b = np.asarray(a, float), np.asarray(b, float)
    ma = a[rng.integers(0, len(a), (resamples, len(a)))].mean(axis=1)
    mb = b[rng.integers(0, len(b), (resamples, len(b)))].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return percentile_interval(np.where(mb > 0, ma / mb, np.nan))


def comparison(a, b) -> dict:
    """``above(a, b)`` with what the table per test shows (paper/headroom.md, amendment of
    2026-12-21): the ratio's 95% interval, its margin (log ratio - log RATIO in half-widths of the
    interval on the log scale, positive where the ratio part holds) and the seeds whose removal alone
    changes whether ``a`` is above ``b``."""
    out = above(a, b)
    lo, hi = ratio_interval(a, b)
    out["ci"] = (lo, hi)
    logs = (math.log(lo), math.log(hi)) if lo > 0 and hi > 0 and math.isfinite(hi) else (math.nan, math.nan)
    out["margin"] = in_half_widths(math.log(out["ratio"]) - math.log(RATIO), logs) if out["ratio"] > 0 else -math.inf
    out["flips"] = seeds_that_flip({"a": list(a), "b": list(b)}, lambda a, b: above(a, b)["above"])
    return out


def welch_difference(a, b, level: float = 0.95) -> dict:
    """mean(a) - mean(b) with its two-sided Welch interval: descriptive, it decides nothing."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    se = math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1)) if se > 0 else math.inf
    half = float(stats.t.ppf(0.5 + level / 2, df)) * se if se > 0 else 0.0
    d = float(a.mean() - b.mean())
    return {"difference": d, "ci": (d - half, d + half)}


def share_margin(share: dict) -> float:
    """The margin of ``share_below_no_preference``: (no-preference share - mean) in half-widths of the
    mean's 95% interval, positive where the mean lies below."""
    return in_half_widths(share["no_preference"] - share["mean"], share["ci"])
