"""The compute table of REPORT.md: the training core-hours of every run in data/index.json, per
group of runs (``COMPUTE_GROUPS``), from the runs' manifests."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from replication.dataview import view_of
from replication.experiments import EXPERIMENTS, plan
from replication.runfiles import FAULTS

COMPUTE_GROUPS = (
    "paper family, seed 0", "paper family, other seeds", "pilot", "sensitivity screen", "sensitivity stage 2",
    "sensitivity ablation", "recon family", "mechanism", "reference ensembles", "reproduction-check faults",
)


def compute_group(run_id: str, experiment: str, seed: int) -> str:
    """The COMPUTE_GROUPS entry of a run (the paper family at other seeds also serves as the
    sensitivity study's reference point p12)."""
    if run_id.split("/", 1)[0] == FAULTS:
        return "reproduction-check faults"
    family = EXPERIMENTS[experiment].family if experiment in EXPERIMENTS else "unknown"
    if family == "paper" and run_id in {r.id for r in plan("pilot")}:
        return "pilot"
    if family == "paper":
        return "paper family, seed 0" if seed == 0 else "paper family, other seeds"
    if family == "sensitivity":
        return {"screen": "sensitivity screen", "full": "sensitivity stage 2"}.get(experiment.split("-")[0],
                                                                                  "sensitivity ablation")
    return {"recon": "recon family", "ensemble": "reference ensembles"}.get(family, family)


def compute_table(data_dir: str | Path) -> pd.DataFrame:
    """Training compute of the runs in data/index.json, per group (COMPUTE_GROUPS): runs, episodes
    trained and core-hours (the manifests' train_wall_seconds, one thread per run, summed over
    resumes; test episodes are not timed). A total row last."""
    view = view_of(data_dir)
    rows = []
    for rid in view.index():
        man = view.manifest(rid)
        rows.append({"group": compute_group(rid, man["experiment"], man["seed"]), "runs": 1,
                     "episodes": man["config"]["episodes"], "core-hours": man.get("train_wall_seconds", 0.0) / 3600})
    df = pd.DataFrame(rows, columns=["group", "runs", "episodes", "core-hours"])
    order = {g: i for i, g in enumerate(COMPUTE_GROUPS)}
    out = df.groupby("group", sort=False).sum(numeric_only=True)
    out = out.loc[sorted(out.index, key=lambda g: order.get(g, len(order)))]
    out.loc["total"] = out.sum()
    return out.astype({"runs": int, "episodes": int})
