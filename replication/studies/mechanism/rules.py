"""The mechanism study's decision rules (paper/mechanism.md) as pure functions of numbers already
read: step 1's count verdict, the shape criterion of a deceiver sweep (step 3) and the ablation's
reading across seeds (step 4). No file is read here (tests/test_layout.py).

All counts are per 1,000 episodes. A "sweep" maps N_d (0-4) to the experiments with that many
deceivers at one point."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from replication.aggregate import PartValue, in_half_widths, part_across_seeds
from replication.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, percentile_interval
from replication.studies.mechanism import design as mechanism_design
from replication.studies.sensitivity import rules as sensitivity_rules
from replication.studies.sensitivity.design import ABLATION_TA_T_DROP, ABLATION_TR_FACTOR

FIRST_SHARE_MAX = 0.5
"""Shape criterion (b): the first deceiver gives less than this share of the rise from 0 to 3."""


def _count_verdict(k: int, n: int) -> str:
    """The verdict when ``k`` of ``n`` reward-only points agree with the prediction."""
    if k == n:
        return "supported"
    return "partly supported" if 3 * k >= 2 * n else "not supported"


def tally(rows: list[dict]) -> tuple[int, int, int]:
    """(points agreeing, points without an outcome yet, points) over the reward-only points."""
    primary = [r["agrees"] for r in rows if not r["secondary"]]
    return sum(bool(a) for a in primary), sum(a is None for a in primary), len(primary)


def criterion_word(outcome: bool | None) -> str:
    """The stage-2 criterion's outcome at a point, as the tables print it."""
    return "n/a" if outcome is None else ("holds" if outcome else "fails")


def mechanism_verdict(rows: list[dict]) -> tuple[str, int, int]:
    """(verdict, points agreeing, points judged) over the reward-only points (paper/mechanism.md)."""
    k, missing, n = tally(rows)
    return ("not yet testable" if missing else _count_verdict(k, n)), k, n


def verdicts_still_open(rows: list[dict]) -> list[str]:
    """The verdicts step 1 can still reach, whatever its missing reward-only points show, best first.
    One verdict means the count is settled before its last runs land (the verdict is still
    reported "not yet testable" until they do: the rule waits for every point)."""
    k, missing, n = tally(rows)
    reach = {_count_verdict(k + j, n) for j in range(missing + 1)}
    return [v for v in ("supported", "partly supported", "not supported") if v in reach]


def still_open_phrase(rows: list[dict]) -> str:
    """What the missing reward-only points can still decide, in words ("" once none is missing)."""
    missing = tally(rows)[1]
    if not missing:
        return ""
    open_ = verdicts_still_open(rows)
    if len(open_) == 1:
        who = "the missing point shows" if missing == 1 else f"the {missing} missing points show"
        return f"whatever {who}, the verdict will be *{open_[0]}*"
    return "the verdict can still be " + " or ".join(f"*{v}*" for v in open_)


# ----------------------------------------------------------------- step 3
def rise_shares(tr) -> list[float]:
    """Tr by N_d (a mapping or sequence indexed 0-4) as shares of its rise from N_d = 0 to 3:
    0 at N_d = 0, 1 at N_d = 3; all NaN where there is no rise (Tr3 <= Tr0)."""
    rise = tr[3] - tr[0]
    return [(tr[k] - tr[0]) / rise if rise > 0 else math.nan for k in range(len(tr))]


def shape(tr: dict[int, float]) -> dict:
    """The shape criterion (paper/mechanism.md, step 3) on Tr by N_d (0-4): (a) rises at each step
    from 0 to 3; (b) first-deceiver share of that rise below 0.5; (c) Tr4 < Tr3."""
    rise = tr[3] - tr[0]
    share = rise_shares(tr)[1]
    a = tr[0] < tr[1] < tr[2] < tr[3]
    b = bool(rise > 0 and share < FIRST_SHARE_MAX)
    c = tr[4] < tr[3]
    return {"rises": a, "first_share": share, "graded": b, "falls_at_4": c, "holds": bool(a and b and c)}


def ablation_verdict(counts: dict[str, dict[int, sensitivity_rules.Counts]]):
    """The step-4 reading across the seeds with both the deception and no-reward arms: (verdict,
    [part (1), part (2)] as aggregate.PartAcrossSeeds, seeds) or (None, [], seeds) with fewer than
    two such seeds, or while a planned seed is missing."""
    seeds = sorted(set(counts["deception"]) & set(counts["none"]))
    if len(seeds) < 2 or len(seeds) < 1 + len(mechanism_design.NO_REWARD_SEEDS):
        return None, [], seeds
    p1 = [PartValue(None, counts["deception"][s].Tr / max(counts["none"][s].Tr, 1.0), low=ABLATION_TR_FACTOR) for s in seeds]
    p2 = [PartValue(None, counts["none"][s].ta_over_t - counts["deception"][s].ta_over_t, low=ABLATION_TA_T_DROP)
          for s in seeds]
    parts = []
    for ps in (p1, p2):
        ps = [PartValue(p.low <= p.value, p.value, low=p.low) for p in ps]
        parts.append(part_across_seeds(ps))
    k = sum(p.holds for p in parts)
    verdict = {2: "deception beyond bodies", 0: "bodies, not deception", 1: "mixed"}[k]
    return verdict, parts, seeds


# ----------------------------------------------------------------- step 5 for steps 1 and 3
IN_SAMPLE = ("p10", "p11", "p12", "p14", "p18")
"""Step 1's points whose stage-2 runs were in data/ when the prediction was written (paper/mechanism.md,
amendment of 2026-12-21 (b)): they shaped it; the other reward-only points test it."""


@dataclass(frozen=True)
class Part:
    """One part of a criterion: ``value`` against ``threshold`` (holding at or above it when
    ``higher_holds``, at or below it otherwise), with its 95% bootstrap interval (lo, hi)."""
    name: str
    value: float
    threshold: float
    higher_holds: bool
    lo: float
    hi: float
    seed: int | None = None
    window: str | None = None

    @property
    def holds(self) -> bool:
        return bool(self.value >= self.threshold if self.higher_holds else self.value <= self.threshold)

    @property
    def margin(self) -> float:
        """(value - threshold) / half-width of the interval, positive on the side where the part holds."""
        return in_half_widths((self.value - self.threshold) * (1 if self.higher_holds else -1), (self.lo, self.hi))


@functools.lru_cache(maxsize=8)
def _draw_weights(sizes: tuple[int, ...], resamples: int) -> tuple[np.ndarray, ...]:
    """For each of several independent sets of ``sizes[i]`` units, ``resamples`` bootstrap draws as
    unit counts (a (resamples, size) array: how often each unit is drawn), from one random state
    seeded BOOTSTRAP_SEED, drawn set after set. Cached: every interval of the same sizes uses the same
    draws, as a fresh random state with the same seed would give."""
    rng, out = np.random.default_rng(BOOTSTRAP_SEED), []
    for n in sizes:
        idx = rng.integers(0, n, (resamples, n)) + n * np.arange(resamples)[:, None]
        out.append(np.bincount(idx.ravel(), minlength=n * resamples).reshape(resamples, n).astype(float))
    return tuple(out)


def _sums(units: dict[str, np.ndarray], weights: np.ndarray) -> dict[str, np.ndarray]:
    """Column sums of ``units`` (arrays of one length) under each row of bootstrap ``weights``."""
    names = list(units)
    sums = weights @ np.column_stack([units[k] for k in names])
    return {k: sums[:, i] for i, k in enumerate(names)}


def criterion_parts(zero: dict[str, np.ndarray], three: dict[str, np.ndarray], seed: int, window: str,
                    resamples: int = BOOTSTRAP_RESAMPLES) -> list[Part]:
    """The stage-2 criterion's two parts in one seed and window, with bootstrap intervals.
    ``zero``, ``three``: per unit (an episode, or a block of episodes) of the N_d = 0 and 3 runs,
    arrays "episodes", "T", "Ta", "Tr" (counts per unit)."""
    w0, w3 = _draw_weights((len(zero["Tr"]), len(three["Tr"])), resamples)
    z, t = _sums(zero, w0), _sums(three, w3)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = (t["Tr"] / t["episodes"]) / (z["Tr"] / z["episodes"])
        ta_t = np.where(t["T"] > 0, t["Ta"] / t["T"], np.nan)
    tr0 = zero["Tr"].sum() / zero["episodes"].sum()
    tr3 = three["Tr"].sum() / three["episodes"].sum()
    value = tr3 / tr0 if tr0 > 0 else math.inf
    ta_t3 = three["Ta"].sum() / three["T"].sum() if three["T"].sum() else math.nan
    return [Part("Tr3/Tr0", float(value), sensitivity_rules.TR_RATIO_MIN, True, *percentile_interval(ratio), seed, window),
            Part("Ta/T3", float(ta_t3), sensitivity_rules.TA_T_MAX, False, *percentile_interval(ta_t), seed, window)]


def deciding(parts: list[Part]) -> list[Part]:
    """The parts that decide a point: all of them where every one holds, else the failing ones."""
    failing = [p for p in parts if not p.holds]
    return failing or list(parts)


def point_margin(parts: list[Part]) -> Part:
    """The deciding part with the smallest margin."""
    return min(deciding(parts), key=lambda p: p.margin)


def point_seeds_to_flip(parts: list[Part]) -> int:
    """1 where the criterion holds; else the number of seeds with a failing part."""
    failing = {p.seed for p in parts if not p.holds}
    return len(failing) if failing else 1


def verdict_fragility(points: list[dict]) -> dict:
    """Step 1's verdict margins. ``points``: per reward-only point, "agrees" (bool), "flip" (seeds
    to flip its outcome) and "margin" (its smallest deciding margin). Gives "seeds_to_flip" (to
    move the count across the nearest verdict boundary), "direction" ("up" or "down"), "near"
    (points within one half-width on the side that would change it), "needed" (points that would
    have to change), "toward" (the verdict they would give) and "fragile"."""
    n, k = len(points), sum(p["agrees"] for p in points)
    now = _count_verdict(k, n)
    need_up = next((j for j in range(1, n - k + 1) if _count_verdict(k + j, n) != now), None)
    need_down = next((j for j in range(1, k + 1) if _count_verdict(k - j, n) != now), None)
    options = []
    for need, direction, agreeing in ((need_up, "up", False), (need_down, "down", True)):
        if need:
            side = [p for p in points if p["agrees"] == agreeing]
            costs = sorted(p["flip"] for p in side)
            options.append((sum(costs[:need]), direction, sum(abs(p["margin"]) < 1 for p in side), need))
    cost, direction, near, needed = min(options)
    return {"seeds_to_flip": cost, "direction": direction, "near": near, "needed": needed,
            "toward": _count_verdict(k + needed if direction == "up" else k - needed, n),
            "fragile": bool(cost <= 1 or near >= needed)}


def shape_parts(per_seed: dict[int, list[float]], resamples: int = BOOTSTRAP_RESAMPLES) -> list[Part]:
    """The shape criterion's parts on seed means of Tr by N_d (``per_seed``: N_d 0-4 -> per-seed
    Tr), with bootstrap intervals over seeds (each N_d resampled on its own); part (c) only where
    ``per_seed`` has N_d = 4."""
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    draws = {}
    for nd in sorted(per_seed):
        v = np.asarray(per_seed[nd], float)
        draws[nd] = v[rng.integers(0, len(v), (resamples, len(v)))].mean(axis=1)
    mean = {nd: float(np.mean(v)) for nd, v in per_seed.items()}
    steps = np.min([draws[k + 1] - draws[k] for k in range(3)], axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(draws[3] > draws[0], (draws[1] - draws[0]) / (draws[3] - draws[0]), np.nan)
    parts = [Part("(a) smallest step", min(mean[k + 1] - mean[k] for k in range(3)), 0.0, True, *percentile_interval(steps)),
             Part("(b) first deceiver's share", rise_shares(mean)[1], FIRST_SHARE_MAX, False, *percentile_interval(share))]
    if 4 in per_seed:
        parts.append(Part("(c) Tr3 - Tr4", mean[3] - mean[4], 0.0, True, *percentile_interval(draws[3] - draws[4])))
    return parts


def shape_seeds_holding(per_seed: dict[int, list[float]]) -> list[int]:
    """Per part (a), (b) and, where ``per_seed`` has N_d = 4, (c): the number of seeds whose own sweep
    (seed i at every N_d) meets it."""
    n = len(per_seed[0])
    sweeps = [shape({4: math.nan, **{nd: per_seed[nd][i] for nd in per_seed}}) for i in range(n)]
    counts = [sum(s["rises"] for s in sweeps), sum(s["graded"] for s in sweeps), sum(s["falls_at_4"] for s in sweeps)]
    return counts if 4 in per_seed else counts[:2]
