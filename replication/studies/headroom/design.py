"""The headroom study's design (paper/headroom.md): which runs it makes, and in which order.

Part 1 sweeps N_d = 0-4 at p03 and N_d = 0-3 at p17 (then N_d = 4 there), seeds 0-4; the runs
data/ already holds at seeds 0-1 (the sensitivity study's full-length runs at N_d = 0 and 3, the
mechanism study's sweep at p03) are those experiments' runs, published under their names
(``Experiment.shared``). Part 2's arms at p03, N_d = 3: deceivers without reward, still deceivers,
evading deceivers. Part 3: hidden roles (``defender_view`` "nearest_first") at N_d = 0 and 3.
Every run has the sensitivity study's stage-2 settings (81,000 training episodes, 1,000 test
episodes, compact log).
"""

from __future__ import annotations

from replication.studies.mechanism import design as mechanism
from replication.studies.sensitivity import design as sensitivity

STUDY_SEEDS = (0, 1, 2, 3, 4)
CONTROL_POINT = "p03"
"""Where part 2's arms and part 3's hidden roles run."""
SWEEPS = {"p03": (0, 1, 2, 3, 4), "p17": (0, 1, 2, 3)}
"""Part 1: N_d of the sweep at each point (p17's N_d = 4 is ``LAST``)."""
LAST = [("p17", 4)]
"""Runs the pre-registration makes only after everything else, if the budget allows."""
CONTROL_ARMS = {
    "none": {"deceiver_reward": "none"},
    "still": {"deceiver_motion": "still"},
    "evade": {"deceiver_reward": "evade"},
}
"""Part 2: the arms at CONTROL_POINT, N_d = 3, besides the full arm (part 1's N_d = 3) and N_d = 0."""
HIDDEN = {"defender_view": "nearest_first"}
HIDDEN_NDS = (0, 3)


def sweep_experiment(pid: str, nd: int) -> str:
    return f"headroom-{pid}-nd{nd}"


def arm_name(arm: str) -> str:
    return f"headroom-{CONTROL_POINT}-{arm}"


def hidden_name(nd: int) -> str:
    return f"headroom-{CONTROL_POINT}-hidden-nd{nd}"


def existing_run(pid: str, nd: int) -> str | None:
    """The experiment whose runs at seeds 0-1 data/ holds for this point and N_d, if any."""
    if nd in (0, 3):
        return sensitivity.full_name(pid, nd)
    if nd in mechanism.SWEEP_NDS and pid in mechanism.read_step1().get("sweep_points", []):  # swept by the mechanism plan
        return mechanism.sweep_name(pid, nd)
    return None


def experiments() -> list[tuple[str, str, dict, tuple[tuple[int, str], ...]]]:
    """(name, description, scene, shared) of every experiment of the study."""
    out = []
    for pid, nds in SWEEPS.items():
        for nd in (*nds, *[k for p, k in LAST if p == pid]):
            other = existing_run(pid, nd)
            shared = tuple((s, other) for s in sensitivity.FULL_SEEDS) if other else ()
            out.append((sweep_experiment(pid, nd), f"headroom sweep, {sensitivity.POINT[pid].label}, N_d = {nd}",
                        {**sensitivity.POINT[pid].scenario, "n_deceivers": nd}, shared))
    scene = sensitivity.POINT[CONTROL_POINT].scenario
    for arm, extra in CONTROL_ARMS.items():
        out.append((arm_name(arm), f"headroom control, {sensitivity.POINT[CONTROL_POINT].label}, N_d = 3, {arm}",
                    {**scene, "n_deceivers": 3, **extra}, ()))
    for nd in HIDDEN_NDS:
        out.append((hidden_name(nd), f"headroom extension, {sensitivity.POINT[CONTROL_POINT].label}, N_d = {nd}, hidden roles",
                    {**scene, "n_deceivers": nd, **HIDDEN}, ()))
    return out


def plan_order() -> list[tuple[str, int]]:
    """(experiment, seed) in the pre-registered order: part 2's arms seed by seed, then part 3, then
    part 1 at p03, then p17, then ``LAST``; runs data/ already holds (seeds 0-1 of the shared
    experiments) are left out by the registry's plan."""
    runs = [(arm_name(a), s) for s in STUDY_SEEDS for a in CONTROL_ARMS]
    runs += [(hidden_name(nd), s) for s in STUDY_SEEDS for nd in HIDDEN_NDS]
    for pid, nds in SWEEPS.items():
        runs += [(sweep_experiment(pid, nd), s) for s in STUDY_SEEDS for nd in nds]
    runs += [(sweep_experiment(pid, nd), s) for pid, nd in LAST for s in STUDY_SEEDS]
    return runs

DETECTABLE = {
    "comparison": "a ratio of 1.44, four times in five (sigma 0.21 of log Tr at p03, N_d = 1-4, seeds 0-1); "
                  "1.4 x 16,575 = 23,200 lies below the highest test Tr in data/, 27,265",
    "shape p03": "(b) was 0.70-0.74 at seeds 0-1, against 0.5",
    "shape p17": "none: sigma 1.38 of log Tr at N_d = 3 (seeds 0-1), so intervals only and no arm comparison",
    "share": "a mean 0.024 below 0.4, four times in five (sd 0.017 with roles visible, seeds 0-1)",
}
"""What each test can detect, as paper/headroom.md states it before the runs (its "Power" section
and the amendment of 2026-12-21); tests/test_headroom_rules.py checks each number is there."""
