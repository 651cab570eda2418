"""The design of the pre-registered sensitivity study (paper/sensitivity.md), as data: its points,
run names, lengths, seeds, windows and thresholds, and the decisions recorded in paper/ (the
stage-1 selection and the selected constants). Design only: nothing here reads a run, and nothing
imports the registry, so the registry (``replication.experiments``) and the mechanism study's
design (``replication.studies.mechanism.design``) build on it. The study's ``read`` module reads
its runs, ``rules`` judges them, ``report`` writes its lines of REPORT.md and ``cli`` records its
decisions.

Design points (``POINTS``): a full factorial over (c', c'') x b, plus three factors varied one at a
time from the base point p05 (c' = 2, c'' = -5, b = -0.3). p12 holds the archive's constants.
Every point runs at N_d = 0 and N_d = 3. Stage 1 (the screen): 25,000 episodes, seeds 0 and 1.
Stage 2: 81,000 episodes, seeds 0 and 1, at the selected points and at p12. The ablation: N_d = 3
with deceivers that have no reward, or that only evade, at p12 and at the screen's best point.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from replication.decision import Decision

SCREEN_EPISODES = 25_000
FULL_EPISODES = 81_000
SCREEN_SEEDS = (0, 1)
FULL_SEEDS = (0, 1)
ABLATION_SEEDS = (0,)
SCREEN_WINDOW = 2_000
"""Training episodes at the end of a screen run over which its responses are taken."""
FULL_WINDOW = 1_000
"""Training episodes at the end of a full-length run over which the criterion is judged (Table 1)."""
TR0_SCREEN_MAX = 4_500
"""Screen filter (i): mean Tr at N_d = 0 per 1,000 episodes at most this (about 3x the paper's 1,446)."""
TA_T_MAX = 0.6
"""Screen filter (ii) and stage-2 criterion: Ta/T at N_d = 3 at most this."""
TR_RATIO_MIN = 2.0
"""Stage-2 criterion: Tr(N_d = 3) >= 2 x Tr(N_d = 0), every seed, training window and test."""
N_SELECT = 4
ABLATION_TR_FACTOR = 1.5
"""Ablation reading: deception is more than extra bodies if test Tr with the deception reward is at
least this times Tr with deceivers without reward ..."""
ABLATION_TA_T_DROP = 0.1
"""... and test Ta/T with the deception reward is at least this much below Ta/T without reward."""
ARCHIVE_POINT = "p12"
BASE_POINT = "p05"


@dataclass(frozen=True)
class Point:
    id: str
    scenario: dict = field(default_factory=dict)
    """Scenario fields that differ from the archive's constants (replication.env.config)."""
    label: str = ""


def _design() -> tuple[Point, ...]:
    points = []
    for cp, cdp in ((1.0, -5.0), (2.0, -5.0), (5.0, -5.0), (10.0, -5.0), (10.0, -10.0), (10.0, -20.0)):
        for b in (-0.05, -0.3, -1.0):
            pid = f"p{len(points) + 1:02d}"
            scen = {k: v for k, v in (("c_prime", cp), ("c_dprime", cdp), ("b", b)) if v != {"c_prime": 10.0, "c_dprime": -5.0, "b": -1.0}[k]}  # noqa: E501
            points.append(Point(pid, scen, f"c'={cp:g} c''={cdp:g} b={b:g}"))
    base = dict(points[4].scenario)
    assert points[4].id == BASE_POINT and base == {"c_prime": 2.0, "b": -0.3}
    for variant, label in (({"target_contact": "defender"}, "target contact l'+l''=0.105"),
                           ({"defender_spawn": "near_targets"}, "defenders start near targets"),
                           ({"defender_accel": 4.0, "defender_max_speed": 1.3}, "defenders as fast as attackers")):
        points.append(Point(f"p{len(points) + 1:02d}", {**base, **variant}, f"{points[4].label}, {label}"))
    return tuple(points)


POINTS: tuple[Point, ...] = _design()
POINT = {p.id: p for p in POINTS}
assert POINT[ARCHIVE_POINT].scenario == {}


def screen_name(pid: str, nd: int) -> str:
    return f"screen-{pid}-nd{nd}"


def full_name(pid: str, nd: int) -> str:
    return f"full-{pid}-nd{nd}"


def ablation_name(pid: str, reward: str) -> str:
    return f"ablate-{pid}-{reward}"


SELECTION_FILE = Path("paper/sensitivity-selection.json")
"""The stage-1 selection (``select``), relative to the repository."""
CHOSEN_FILE = Path("paper/selected-constants.json")
"""The constants selected at stage 2 for the seeds study (``choose``), relative to the repository."""


SELECTION = Decision(SELECTION_FILE, "paper/sensitivity.md, Stage 1 decision")
CHOSEN = Decision(CHOSEN_FILE, "paper/sensitivity.md, Selection")


def read_chosen(repo_dir: Path | None = None) -> dict:
    """The constants the study selected for the seeds study (paper/selected-constants.json,
    written by ``python -m replication study sensitivity choose``), or {} before stage 2 is judged."""
    return CHOSEN.at(repo_dir).read()


def ablation_points() -> list[str]:
    """The points of the ablation (paper/sensitivity.md, "Ablation" and the amendment of
    2026-12-16): p12, the screen's best point once selected, and the point the Selection names."""
    best = read_selection().get("best")
    return list(dict.fromkeys(p for p in (ARCHIVE_POINT, best, read_chosen().get("point")) if p))


def selected_ablation_point() -> str | None:
    """The point the Selection names, if the ablation is run there in addition to the original
    design (neither p12 nor the screen's best point); its evade arm is recon-control at seed 0."""
    point = read_chosen().get("point")
    return point if point and point not in (ARCHIVE_POINT, read_selection().get("best")) else None


def read_selection(repo_dir: Path | None = None) -> dict:
    """The stage-1 selection (written by ``python -m replication study sensitivity select``), or {}."""
    return SELECTION.at(repo_dir).read()


ABLATION_ARMS = ("deception", "none", "evade", "no deceivers")
"""The ablation's runs at one point, seed 0: N_d = 3 with the deception reward (the stage-2 run),
with deceivers without reward, with evading deceivers, and N_d = 0 (the stage-2 run)."""


def ablation_experiment(pid: str, arm: str) -> str:
    return {"deception": full_name(pid, 3), "no deceivers": full_name(pid, 0)}.get(arm) or ablation_name(pid, arm)
