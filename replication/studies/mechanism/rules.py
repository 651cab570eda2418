"""The mechanism study's decision rules (paper/mechanism.md) as pure functions of numbers already
read: step 1's count verdict, the shape criterion of a deceiver sweep (step 3) and the ablation's
reading across seeds (step 4). No file is read here (tests/test_layout.py).

All counts are per 1,000 episodes. A "sweep" maps N_d (0-4) to the experiments with that many
deceivers at one point."""

from __future__ import annotations

import math

from replication.aggregate import PartValue, part_across_seeds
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
