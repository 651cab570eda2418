"""The mechanism study's runs read from data/ (through a ``replication.dataview.DataView``, or a
data folder): step 1's rows, Tr as a product (step 2), the sweeps' Tr (step 3), the ablation's
counts at p14 (step 4), and the platforms that made the runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from replication.dataview import view_of
from replication.experiments import RECON_SEEDS, Run
from replication.metrics import decompose_tr
from replication.numerics import short_label
from replication.paper import reference_counts as paper_reference
from replication.runfiles import LOG, TEST_REACH
from replication.studies.mechanism import design as mechanism_design
from replication.studies.mechanism import rules as mechanism_rules
from replication.studies.sensitivity import design as sensitivity_design
from replication.studies.sensitivity import read as sensitivity_read
from replication.studies.sensitivity import rules as sensitivity_rules


# ----------------------------------------------------------------- step 1
def step1_rows(data_dir: Path) -> list[dict]:
    """Per point with a prediction (mechanism.judged_points): c', c'', b, the prediction, per seed
    the criterion's quantities, and the outcome (None while a run is missing)."""
    rows = []
    for pid in mechanism_design.judged_points():
        cp, cdp, b = mechanism_design.reward_values(pid)
        pairs = {s: sensitivity_read.paired_counts(data_dir, sensitivity_design.full_name(pid, 0),
                                                   sensitivity_design.full_name(pid, 3), s)
                 for s in sensitivity_design.FULL_SEEDS}
        done = [p for p in pairs.values() if p is not None]
        outcome = sensitivity_rules.meets_criterion(done) if len(done) == len(sensitivity_design.FULL_SEEDS) else None
        pred = mechanism_design.predicted(pid)
        rows.append({"point": pid, "c_prime": cp, "c_dprime": cdp, "b": b, "predicted": pred, "pairs": pairs,
                     "criterion": outcome, "agrees": None if outcome is None else outcome == pred,
                     "secondary": pid in mechanism_design.SECONDARY})
    return rows


UNIT_COLUMNS = ("episodes", "T", "Ta", "Tr")


def window_units(data_dir, experiment: str, seed: int) -> dict[str, dict[str, np.ndarray]] | None:
    """A full-length run's units for step 5's bootstrap: "train", one per 100-episode block of the
    last FULL_WINDOW training episodes; "test", one per test episode; each a dict of arrays
    (UNIT_COLUMNS: episodes in the unit, and its T, Ta, Tr). None unless the run is in data/ at
    full length."""
    view = view_of(data_dir)
    got = view.full_run(experiment, seed)
    if got is None:
        return None
    log, episodes, folder = got
    last = log[log["first_episode"] >= episodes - sensitivity_design.FULL_WINDOW]
    test = view.test_log(folder).assign(episodes=1)
    return {w: {k: frame[k].to_numpy(float) for k in UNIT_COLUMNS} for w, frame in (("train", last), ("test", test))}


def step1_parts(data_dir, rows: list[dict]) -> dict[str, list]:
    """Per step-1 point with every run in data/: the criterion's parts (mechanism rules.Part) per
    seed and window, with their bootstrap intervals (paper/mechanism.md, amendment of 2026-12-21 (b))."""
    view = view_of(data_dir)
    memo = view.derived("mechanism step-1 parts", dict)  # the report and the summary both ask
    for r in rows:
        if r["criterion"] is None or r["point"] in memo:
            continue
        parts = []
        for s in sensitivity_design.FULL_SEEDS:
            zero = window_units(view, sensitivity_design.full_name(r["point"], 0), s)
            three = window_units(view, sensitivity_design.full_name(r["point"], 3), s)
            for w in ("train", "test"):
                parts += mechanism_rules.criterion_parts(zero[w], three[w], s, w)
        memo[r["point"]] = parts
    return {r["point"]: memo[r["point"]] for r in rows if r["point"] in memo}


def step1_margins(data_dir, rows: list[dict]) -> dict | None:
    """Step 5 for step 1, once every point is judged (None before): "points", per point its
    "nearest" deciding part (rules.point_margin) and "flip" (rules.point_seeds_to_flip) beside the
    row's own keys; "verdict", rules.verdict_fragility over the reward-only points; "split", per
    sample ("shaped", "tests") the (points agreeing, points) of the reward-only points."""
    if any(r["criterion"] is None for r in rows):
        return None
    parts = step1_parts(data_dir, rows)
    points = [{**r, "nearest": mechanism_rules.point_margin(parts[r["point"]]),
               "flip": mechanism_rules.point_seeds_to_flip(parts[r["point"]])} for r in rows]
    judged = [{"agrees": p["agrees"], "flip": p["flip"], "margin": p["nearest"].margin} for p in points if not p["secondary"]]
    split = {}
    for name, inside in (("shaped", True), ("tests", False)):
        g = [p for p in points if not p["secondary"] and (p["point"] in mechanism_rules.IN_SAMPLE) == inside]
        split[name] = (sum(p["agrees"] for p in g), len(g))
    return {"points": points, "verdict": mechanism_rules.verdict_fragility(judged), "split": split}


def made_on(data_dir: Path, pid: str) -> list[str]:
    """The numeric platforms (numerics.short_label) of a point's step-1 runs in data/, sorted."""
    return platforms_of(data_dir, [(sensitivity_design.full_name(pid, nd), s) for nd in (0, 3) for s in sensitivity_design.FULL_SEEDS])


def platforms_of(data_dir: Path, runs) -> list[str]:
    """The numeric platforms (numerics.short_label) that made the (experiment, seed) runs found in
    data/, sorted; a run without a readable manifest is left out."""
    view, labels = view_of(data_dir), set()
    for exp, s in runs:
        try:
            labels.add(short_label(view.manifest(Run(exp, s).folder)["numeric_platform"]))
        except (OSError, ValueError, KeyError, TypeError):
            continue
    return sorted(labels)


def step1_record(data_dir: Path) -> dict:
    """Step 1's outcome as paper/mechanism-step1.json records it: the verdict, each point's
    criterion, the distance D of the points where it holds, and ``sweep_points``: up to
    mechanism.MAX_SWEEPS of those (the selected point excepted), smallest D first. ValueError while
    a step-1 run is missing."""
    rows = step1_rows(data_dir)
    if any(r["criterion"] is None for r in rows):
        raise ValueError("step 1 is incomplete: runs missing at " + ", ".join(r["point"] for r in rows if r["criterion"] is None))
    holding = [r["point"] for r in rows if r["criterion"]]
    verdicts = sensitivity_rules.stage2_verdicts(sensitivity_read.stage2_table(data_dir, holding), paper_reference()) if holding else {}
    order = sorted((verdicts[p]["distance"], p) for p in holding if p in mechanism_design.sweep_candidates())
    verdict, k, n = mechanism_rules.mechanism_verdict(rows)
    return {"rule": "paper/mechanism.md, steps 1 and 3", "verdict": verdict, "agreeing": k, "judged": n,
            "criterion": {r["point"]: r["criterion"] for r in rows},
            "distance": {p: verdicts[p]["distance"] for p in holding},
            "sweep_points": [p for _, p in order[:mechanism_design.MAX_SWEEPS]]}


# ----------------------------------------------------------------- step 2
def decomposition(data_dir, folder: str, window: int = sensitivity_design.FULL_WINDOW) -> dict:
    """Tr as a product in the run published in ``folder`` of ``data_dir`` (a data folder or a
    DataView): {"test": decompose_tr of its test episodes, "train": the last ``window`` training
    episodes (reach share and dwell; None without a per-episode log)}."""
    view = view_of(data_dir)
    out = {"test": decompose_tr(view.csv(folder, TEST_REACH)), "train": None}
    if LOG in view.outputs(folder):
        log = view.csv(folder, LOG)[["episode", "Tr"]]
        last = log[log["episode"] >= log["episode"].max() + 1 - window]
        hit = last["Tr"] > 0
        out["train"] = {"episodes": len(last), "reach_share": float(hit.mean()),
                        "dwell": float(last.loc[hit, "Tr"].mean()) if hit.any() else 0.0,
                        "Tr_per_1000": 1000.0 * float(last["Tr"].mean())}
    return out


def sweep_experiments(pid: str | None) -> dict[int, str]:
    """N_d -> experiment of the sweep at a point: the paper family (None: the archive's constants,
    seed 0), the recon family at the selected point, or the step-3 sweep."""
    if pid is None:
        return {nd: ("main" if nd == 3 else f"sweep-nd{nd}") for nd in range(5)}
    if pid == sensitivity_design.read_chosen().get("point"):
        return {nd: ("recon-main" if nd == 3 else f"recon-sweep-nd{nd}") for nd in range(5)}
    return {nd: (sensitivity_design.full_name(pid, nd) if nd in (0, 3) else mechanism_design.sweep_name(pid, nd)) for nd in range(5)}


def sweep_seeds(pid: str | None) -> tuple[int, ...]:
    if pid is None:
        return (0,)
    if pid == sensitivity_design.read_chosen().get("point"):
        return RECON_SEEDS
    return mechanism_design.SEEDS


def decomposition_table(data_dir: Path, pid: str | None, seeds=None) -> pd.DataFrame:
    """One row per N_d of a sweep: the test decomposition's seed means (reach share, first step,
    dwell, Tr per 1,000) and, where per-episode logs exist, the training window's; the number of
    seeds the row averages. Rows only where every seed's run is in data/."""
    view, rows = view_of(data_dir), []
    for nd, exp in sweep_experiments(pid).items():
        parts = []
        for s in seeds or sweep_seeds(pid):
            folder = Run(exp, s).folder
            if TEST_REACH not in view.outputs(folder):
                parts = None
                break
            parts.append(decomposition(view, folder))
        if not parts:
            continue
        row = {"N_d": nd, "seeds": len(parts)}
        for k in ("reach_share", "first_step", "dwell", "Tr_per_1000"):
            row[f"test_{k}"] = float(np.mean([p["test"][k] for p in parts]))
        if all(p["train"] for p in parts):
            for k in ("reach_share", "dwell", "Tr_per_1000"):
                row[f"train_{k}"] = float(np.mean([p["train"][k] for p in parts]))
        rows.append(row)
    return pd.DataFrame(rows)


def step1_decomposition(data_dir: Path, step1: list[dict] | None = None) -> pd.DataFrame:
    """Tr as a product at step 1's points: one row per point and N_d (0, 3) whose runs at both of
    ``sensitivity.FULL_SEEDS`` are in data/, with the seed means of the test decomposition (reach
    share, first step, dwell, Tr per 1,000 test episodes). ``step1``: step1_rows, if already read."""
    view, rows = view_of(data_dir), []
    for r in step1_rows(view) if step1 is None else step1:
        for nd in (0, 3):
            folders = [Run(sensitivity_design.full_name(r["point"], nd), s).folder for s in sensitivity_design.FULL_SEEDS]
            if not all(TEST_REACH in view.outputs(d) for d in folders):
                continue
            parts = [decompose_tr(view.csv(d, TEST_REACH)) for d in folders]
            rows.append({"point": r["point"], "c_sum": r["c_prime"] + r["c_dprime"], "b": r["b"], "N_d": nd,
                         "secondary": r["secondary"], "criterion": r["criterion"],
                         **{k: float(np.mean([p[k] for p in parts])) for k in ("reach_share", "first_step", "dwell",
                                                                                "Tr_per_1000")}})
    return pd.DataFrame(rows, columns=["point", "c_sum", "b", "N_d", "secondary", "criterion", "reach_share",
                                       "first_step", "dwell", "Tr_per_1000"])


def sweep_frame(data_dir: Path, pid: str | None) -> pd.DataFrame:
    """Long form of a sweep, one row per N_d and seed with the run in data/: Tr and Ta/T in the last
    1,000 training episodes and in test, and the test decomposition (reach share, first step, dwell)."""
    view, rows = view_of(data_dir), []
    for nd, exp in sweep_experiments(pid).items():
        for s in sweep_seeds(pid):
            got = sensitivity_read.run_counts(view, exp, s, sensitivity_design.FULL_WINDOW)
            folder = Run(exp, s).folder
            if got is None or TEST_REACH not in view.outputs(folder):
                continue
            dec = decompose_tr(view.csv(folder, TEST_REACH))
            rows.append({"N_d": nd, "seed": s, "Tr_train": got[0].Tr, "Tr_test": got[1].Tr,
                         "TaT_train": got[0].ta_over_t, "TaT_test": got[1].ta_over_t, "reach_share": dec["reach_share"],
                         "first_step": dec["first_step"], "dwell": dec["dwell"]})
    return pd.DataFrame(rows, columns=["N_d", "seed", "Tr_train", "Tr_test", "TaT_train", "TaT_test", "reach_share",
                                       "first_step", "dwell"])


def sweep_per_seed(data_dir: Path, pid: str | None, seeds=None) -> dict[str, dict[int, list[float]]] | None:
    """Per-seed Tr by N_d in the last 1,000 training episodes ("train") and in test ("test"), seeds
    in the order of ``seeds`` (default: the sweep's), or None while a run of the sweep is missing."""
    out = {"train": {}, "test": {}}
    for nd, exp in sweep_experiments(pid).items():
        got = [sensitivity_read.run_counts(data_dir, exp, s, sensitivity_design.FULL_WINDOW) for s in seeds or sweep_seeds(pid)]
        if any(g is None for g in got):
            return None
        out["train"][nd] = [g[0].Tr for g in got]
        out["test"][nd] = [g[1].Tr for g in got]
    return out


def sweep_tr(data_dir: Path, pid: str | None, seeds=None) -> dict[str, dict[int, float]] | None:
    """Seed means of Tr by N_d in the last 1,000 training episodes ("train") and in test ("test"),
    or None while a run of the sweep is missing."""
    per_seed = sweep_per_seed(data_dir, pid, seeds)
    if per_seed is None:
        return None
    return {split: {nd: float(np.mean(v)) for nd, v in by_nd.items()} for split, by_nd in per_seed.items()}


def sweep_points() -> list[str | None]:
    """The sweeps there are or will be: the archive's constants, the selected point, step 3's."""
    return [None, sensitivity_design.read_chosen().get("point"), *mechanism_design.read_step1().get("sweep_points", [])]


# ----------------------------------------------------------------- step 4
ARMS = {"deception": "recon-main", "none": sensitivity_design.ablation_name(mechanism_design.ABLATION_POINT, "none"),
        "evade": "recon-control", "no deceivers": "recon-sweep-nd0"}


def ablation_counts(data_dir: Path) -> dict[str, dict[int, sensitivity_rules.Counts]]:
    """Arm -> seed -> test counts at p14, for the seeds (0-4) at which data/ holds the arm's run."""
    out = {}
    for arm, exp in ARMS.items():
        out[arm] = {}
        for s in (0, *mechanism_design.NO_REWARD_SEEDS):
            got = sensitivity_read.run_counts(data_dir, exp, s, sensitivity_design.FULL_WINDOW)
            if got is not None:
                out[arm][s] = got[1]
    return out
