"""Counts per 1,000 episodes of one run: ``Counts`` (T, Ta, Tr and the lured share), from a
compact training log's last episodes (``window_counts``) or from a run's test statistics
(``test_counts``). Pure: the frames and dicts come from replication.dataview. The studies'
rules and ``reproduce`` share them.

T: steps in which a defender touches an attacking agent; Ta: those on attackers; Tr: steps in
which an attacker is on a target (paper/claims.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Counts:
    """T, Ta, Tr per 1,000 episodes over some episodes of one run."""

    T: float
    Ta: float
    Tr: float
    lured: float | None = None

    @property
    def ta_over_t(self) -> float:
        return self.Ta / self.T if self.T else math.nan


def window_counts(blocks, window: int, episodes: int) -> Counts:
    """Counts per 1,000 episodes over the last ``window`` training episodes, from a compact log
    (replication.metrics.blocks: first_episode, episodes, T, Ta, Tr, lured)."""
    last = blocks[blocks["first_episode"] >= episodes - window]
    n = int(last["episodes"].sum())
    if n != window:
        raise ValueError(f"the log covers {n} of the last {window} episodes")
    per = 1000.0 / n
    lured = float((last["lured"] * last["episodes"]).sum() / n)
    return Counts(float(last["T"].sum()) * per, float(last["Ta"].sum()) * per, float(last["Tr"].sum()) * per, lured)


def test_counts(stats: dict) -> Counts:
    per = 1000.0 / stats["episodes"]
    return Counts(stats["T"] * per, stats["Ta"] * per, stats["Tr"] * per, stats.get("lured"))
