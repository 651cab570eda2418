"""The design of the mechanism and ablation study (paper/mechanism.md), as data.

Step 1 tests the archive's stated mechanism: the stage-2 criterion (paper/sensitivity.md) should
hold at every screened point with c' + c'' <= 0 and b in {-0.3, -1}, and fail wherever
c' + c'' > 0. It runs, at 81,000 episodes and seeds 0-1, N_d = 0 and 3 at every such point that
stage 2 did not already run (the sensitivity family's ``full-pXX-nd{0,3}`` experiments).
Step 3 runs the whole deceiver sweep (N_d = 1, 2, 4 besides) at the points where step 1 finds the
criterion holding, recorded in paper/mechanism-step1.json. Step 4 seeds the no-reward ablation at
the selected point (``ablate-p14-none``, seeds 1-4). Design only: no reading of runs here.
"""

from __future__ import annotations

from pathlib import Path

from replication.decision import Decision
from replication.studies.sensitivity import design as sensitivity_design

STEP1_FILE = Path("paper/mechanism-step1.json")
STEP1 = Decision(STEP1_FILE, "paper/mechanism.md, steps 1 and 3")
"""Step 1's outcome, recorded once (``python -m replication study mechanism record-step1``)."""
SEEDS = (0, 1)
ABLATION_POINT = "p14"
NO_REWARD_SEEDS = (1, 2, 3, 4)
SWEEP_NDS = (1, 2, 4)
"""The deceiver counts step 3 adds to step 1's N_d = 0 and 3."""
BUDGET_CORE_HOURS = 20.0
SECONDARY = ("p19", "p20", "p21")
"""Points that also change the geometry or the defenders' speed (variants of p05): tested and
reported apart from the reward-only points."""


def reward_values(pid: str) -> tuple[float, float, float]:
    """(c', c'', b) of a design point (the archive's constants where the point does not set them)."""
    scen = sensitivity_design.POINT[pid].scenario
    return scen.get("c_prime", 10.0), scen.get("c_dprime", -5.0), scen.get("b", -1.0)


def predicted(pid: str) -> bool | None:
    """The mechanism's prediction for the stage-2 criterion at a point: True where c' + c'' <= 0
    and b in {-0.3, -1}; False where c' + c'' > 0; None (no prediction) otherwise."""
    cp, cdp, b = reward_values(pid)
    if cp + cdp > 0:
        return False
    return True if b in (-0.3, -1.0) else None


def stage2_points() -> tuple[str, ...]:
    """The points stage 2 of the sensitivity study ran at full length (p12 and the selection)."""
    return (sensitivity_design.ARCHIVE_POINT, *sensitivity_design.read_selection().get("stage2", []))


def step1_points() -> tuple[str, ...]:
    """Points step 1 runs: predicted to hold and not yet at full length; reward-only points first
    (by id), then the SECONDARY variants."""
    done = set(stage2_points())
    todo = [p.id for p in sensitivity_design.POINTS if predicted(p.id) is True and p.id not in done]
    return tuple(sorted(todo, key=lambda pid: (pid in SECONDARY, pid)))


def judged_points() -> tuple[str, ...]:
    """Every point with a prediction and full-length runs once step 1 is done: step 1's points and
    the stage-2 points (the side where c' + c'' > 0 is stage 2's)."""
    return tuple(sorted({*step1_points(), *(p for p in stage2_points() if predicted(p) is not None)}))


def sweep_candidates() -> tuple[str, ...]:
    """Points step 3 may sweep: those predicted to hold (step 1's and stage 2's), but the selected
    point, whose sweep the recon family holds."""
    chosen = sensitivity_design.read_chosen().get("point")
    return tuple(p for p in judged_points() if predicted(p) and p != chosen)


MAX_SWEEPS = 3
"""Step 3 sweeps at most this many points (the budget: about 1.7 core-hours each)."""


def sweep_name(pid: str, nd: int) -> str:
    return f"sweep-{pid}-nd{nd}"


def read_step1(repo_dir: Path | None = None) -> dict:
    """Step 1's recorded outcome (paper/mechanism-step1.json): {"sweep_points": [...], ...}, or {}."""
    return STEP1.at(repo_dir).read()
