"""The sensitivity study's decision rules (paper/sensitivity.md) as pure functions of counts already
read: responses, the screen's score and selection, the stage-2 criterion, the distance to the
paper's tables, the choice of constants and the ablation reading. No file is read here
(tests/test_layout.py).

All counts are per 1,000 episodes; Ta/T is the share of defender-attacking contacts made on
attackers."""

from __future__ import annotations

import math
from dataclasses import dataclass

from replication.counts import Counts
from replication.studies.sensitivity.design import (
    ABLATION_TA_T_DROP,
    ABLATION_TR_FACTOR,
    ARCHIVE_POINT,
    FULL_SEEDS,
    N_SELECT,
    SCREEN_SEEDS,
    TA_T_MAX,
    TR0_SCREEN_MAX,
    TR_RATIO_MIN,
)


# ----------------------------------------------------------------- responses
def tr_ratio(tr3: float, tr0: float) -> float:
    return tr3 / max(tr0, 1.0)


def screen_score(tr3: float, tr0: float) -> float:
    """Ranking score of the screen: log((Tr3 + 100) / (Tr0 + 100))."""
    return math.log((tr3 + 100.0) / (tr0 + 100.0))


@dataclass(frozen=True)
class ScreenResult:
    point: str
    tr0: float
    """Mean over seeds of Tr at N_d = 0, last 2,000 training episodes, per 1,000 episodes."""
    tr3: float
    ta_t3: float
    """Mean over seeds of Ta/T at N_d = 3 (same window)."""
    lured3_test: float
    score: float
    """Mean over seeds (paired by seed) of ``screen_score``."""

    @property
    def low_tr0(self) -> bool:
        return self.tr0 <= TR0_SCREEN_MAX

    @property
    def luring(self) -> bool:
        return self.ta_t3 <= TA_T_MAX


def select(results: list[ScreenResult], n: int = N_SELECT) -> list[str]:
    """The stage-2 points, in rank order (paper/sensitivity.md, "Stage 1 decision"):
    1. points passing both filters, by score (highest first; ties: lower Ta/T at N_d = 3);
    2. then points passing filter (i) only, by Ta/T at N_d = 3 (lowest first);
    3. then the rest, by Tr at N_d = 0 (lowest first).
    The archive point p12 runs at stage 2 in any case and takes no place here."""
    pool = [r for r in results if r.point != ARCHIVE_POINT]
    both = sorted((r for r in pool if r.low_tr0 and r.luring), key=lambda r: (-r.score, r.ta_t3, r.point))
    low = sorted((r for r in pool if r.low_tr0 and not r.luring), key=lambda r: (r.ta_t3, r.point))
    rest = sorted((r for r in pool if not r.low_tr0), key=lambda r: (r.tr0, r.point))
    return [r.point for r in (both + low + rest)[:n]]


def meets_criterion(pairs: list[tuple[Counts, Counts, Counts, Counts]]) -> bool:
    """Stage-2 criterion at a point. ``pairs``: per seed, (train N_d=0, test N_d=0, train N_d=3,
    test N_d=3). Holds if for every seed, in the training window and in the test episodes,
    Tr(N_d = 3) >= 2 x Tr(N_d = 0) and Ta/T at N_d = 3 <= 0.6."""
    if not pairs:
        return False
    for train0, test0, train3, test3 in pairs:
        for zero, three in ((train0, train3), (test0, test3)):
            if not three.Tr >= TR_RATIO_MIN * zero.Tr:
                return False
            if not three.ta_over_t <= TA_T_MAX:
                return False
    return True


def paper_distance(ours: dict[tuple[str, int], Counts], paper: dict[tuple[str, int], dict[str, float]]) -> float:
    """Mean of |ln(max(ours, 1) / paper)| over {train window, test} x {N_d = 0, 3} x {T, Ta, Tr};
    ``ours`` holds seed means, keyed like ``paper`` by (split, N_d) with split "train" or "test"."""
    terms = []
    for key, ref in paper.items():
        c = ours[key]
        for q in ("T", "Ta", "Tr"):
            terms.append(abs(math.log(max(getattr(c, q), 1.0) / ref[q])))
    return sum(terms) / len(terms)


def screen_results(table) -> list[ScreenResult]:
    """Seed means of the points whose every screen run is published."""
    out = []
    for pid, g in table.groupby("point", sort=True):
        if len(g) < len(SCREEN_SEEDS):
            continue
        out.append(ScreenResult(pid, float(g["Tr0"].mean()), float(g["Tr3"].mean()), float(g["TaT3"].mean()),
                                float(g["lured3_test"].mean()), float(g["score"].mean())))
    return out


def stage2_verdicts(t2, paper: dict) -> dict[str, dict]:
    """Per stage-2 point with every seed done: whether the criterion holds, and the distance D."""
    out = {}
    for pid, g in t2.groupby("point", sort=False):
        if len(g) < len(FULL_SEEDS):
            continue
        pairs = [(Counts(r.T0_train, r.Ta0_train, r.Tr0_train), Counts(r.T0_test, r.Ta0_test, r.Tr0_test),
                  Counts(r.T3_train, r.Ta3_train, r.Tr3_train), Counts(r.T3_test, r.Ta3_test, r.Tr3_test)) for r in g.itertuples()]
        out[pid] = {"criterion": meets_criterion(pairs), "distance": paper_distance(seed_means(g), paper)}
    return out


def seed_means(g) -> dict[tuple[str, int], Counts]:
    """Counts of one stage-2 point averaged over its seeds' rows, keyed by (split, N_d)."""
    return {(sp, nd): Counts(g[f"T{nd}_{sp}"].mean(), g[f"Ta{nd}_{sp}"].mean(), g[f"Tr{nd}_{sp}"].mean())
            for sp in ("train", "test") for nd in (0, 3)}


def held_out_label(rows: list[dict], n_seeds: int) -> str | None:
    """"confirmed", "partly confirmed" or "not confirmed" once all ``n_seeds`` held-out seeds are
    in ``rows`` (``held_out_criterion``), else None."""
    if len(rows) < n_seeds:
        return None
    k = sum(r["holds"] for r in rows)
    return "confirmed" if k == n_seeds else ("partly confirmed" if k else "not confirmed")


def choose(verdicts: dict[str, dict]) -> str | None:
    """The selected point (paper/sensitivity.md, "Selection"): the smallest distance D among the
    points where the criterion holds; None if it holds nowhere."""
    ok = sorted((v["distance"], pid) for pid, v in verdicts.items() if v["criterion"])
    return ok[0][1] if ok else None


def ablation_parts(deception: Counts, none: Counts) -> tuple[bool, bool]:
    """The two parts of the pre-registered ablation reading (test episodes): Tr with the deception
    reward >= 1.5 x Tr without reward; Ta/T with it at least 0.1 lower."""
    return (bool(deception.Tr >= ABLATION_TR_FACTOR * none.Tr),
            bool(deception.ta_over_t <= none.ta_over_t - ABLATION_TA_T_DROP))


def deception_beyond_bodies(deception: Counts, none: Counts) -> bool:
    """The ablation reading (one seed: a description, not a verdict): both ``ablation_parts`` hold."""
    return all(ablation_parts(deception, none))


def ablation_arms(t) -> dict[str, dict[str, Counts]]:
    """Per point of an ``ablation_table``, its arms' test counts (arm -> Counts)."""
    return {pid: {r.arm: Counts(r.T_test, r.Ta_test, r.Tr_test) for r in g.itertuples()}
            for pid, g in t.groupby("point", sort=False)}


def points_that_hold(chosen: dict) -> list[str]:
    """The stage-2 points at which the pre-registered criterion holds, as recorded in ``chosen``
    (paper/selected-constants.json)."""
    return [pid for pid, v in chosen.get("stage2", {}).items() if v.get("criterion")]
