"""The sensitivity study's runs read from data/ (through a ``replication.dataview.DataView``,
or a data folder): the counts of a run, the screen's and stage 2's tables, the held-out seeds and
the ablation's table."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pandas as pd

from replication.counts import Counts
from replication.dataview import view_of
from replication.experiments import Run
from replication.metrics import block_totals
from replication.plotting import block_sums
from replication.runfiles import MANIFEST
from replication.studies.sensitivity.design import (
    ABLATION_ARMS,
    ABLATION_SEEDS,
    ARCHIVE_POINT,
    FULL_SEEDS,
    FULL_WINDOW,
    POINTS,
    SCREEN_SEEDS,
    SCREEN_WINDOW,
    ablation_experiment,
    ablation_points,
    full_name,
    read_selection,
    screen_name,
)
from replication.studies.sensitivity.rules import meets_criterion, screen_score, tr_ratio


# ----------------------------------------------------------------- reading the study's runs
def _run_folder(data_dir: Path, experiment: str, seed: int) -> Path:
    """The folder under data/ that holds the study's run (``Run.folder``: some of its runs are
    published under another experiment's name, replication.experiments._sensitivity_shared)."""
    return Path(data_dir) / Run(experiment, seed).folder


def run_counts(data, experiment: str, seed: int, window: int) -> tuple[Counts, Counts] | None:
    """(training window, test) counts of a published run, or None if it is not in data/ at the
    experiment's full length. ``data``: a data folder or a ``replication.dataview.DataView``."""
    return view_of(data).counts(experiment, seed, window)


def tr_curve(data_dir: Path, experiment: str, seed: int, block: int = 1000):
    """Tr per 1,000 episodes in consecutive blocks of ``block`` training episodes of a published
    full-length run, indexed by the block's last episode; None if the run is not in data/."""
    got = view_of(data_dir).full_run(experiment, seed)
    if got is None:
        return None
    tr = block_sums(block_totals(got[0]), ["Tr"], block)["Tr"] * (1000.0 / block)
    return tr.set_axis(tr.index * 1000).rename_axis("episode")


def screen_table(data_dir: Path = Path("data")):
    """One row per point and seed with both screen runs published: the responses of the screen."""
    rows = []
    for p in POINTS:
        for s in SCREEN_SEEDS:
            zero = run_counts(data_dir, screen_name(p.id, 0), s, SCREEN_WINDOW)
            three = run_counts(data_dir, screen_name(p.id, 3), s, SCREEN_WINDOW)
            if zero is None or three is None:
                continue
            (tr0, te0), (tr3, te3) = zero, three
            rows.append({"point": p.id, "label": p.label, "seed": s, "Tr0": tr0.Tr, "Tr3": tr3.Tr,
                         "ratio": tr_ratio(tr3.Tr, tr0.Tr), "score": screen_score(tr3.Tr, tr0.Tr),
                         "TaT3": tr3.ta_over_t, "T3": tr3.T, "Ta3": tr3.Ta, "lured3_test": te3.lured,
                         "Tr0_test": te0.Tr, "Tr3_test": te3.Tr, "TaT3_test": te3.ta_over_t})
    return pd.DataFrame(rows)


def paired_counts(data_dir: Path, zero: str, three: str, seed: int) -> tuple[Counts, ...] | None:
    """(train N_d=0, test N_d=0, train N_d=3, test N_d=3) counts of experiments ``zero`` and
    ``three`` at ``seed`` (training window: the last FULL_WINDOW episodes), the argument of
    ``meets_criterion``; None unless both are in data/ at full length."""
    a, b = run_counts(data_dir, zero, seed, FULL_WINDOW), run_counts(data_dir, three, seed, FULL_WINDOW)
    return None if a is None or b is None else (*a, *b)


def stage2_table(data_dir: Path = Path("data"), points=None):
    """One row per stage-2 point and seed with all four of its runs published (train window and test)."""
    rows = []
    for pid in points or [ARCHIVE_POINT, *read_selection().get("stage2", [])]:
        for s in FULL_SEEDS:
            counts = paired_counts(data_dir, full_name(pid, 0), full_name(pid, 3), s)
            if counts is None:
                continue
            row = {"point": pid, "seed": s}
            for (split, nd), c in zip((("train", 0), ("test", 0), ("train", 3), ("test", 3)), counts):
                row.update({f"{q}{nd}_{split}": getattr(c, q) for q in ("T", "Ta", "Tr")})
            rows.append(row)
    return pd.DataFrame(rows)


def held_out_criterion(data_dir: Path, seeds) -> list[dict]:
    """The stage-2 criterion at each of ``seeds`` (the recon family's seeds that took no part in
    the selection; paper/aggregation.md, amendment of 2026-12-16 (b)) where data/ holds recon-main
    and recon-sweep-nd0: [{"seed", "counts": (train N_d=0, test N_d=0, train N_d=3, test N_d=3),
    "holds"}]."""
    out = []
    for s in seeds:
        counts = paired_counts(data_dir, "recon-sweep-nd0", "recon-main", s)
        if counts is not None:
            out.append({"seed": s, "counts": counts, "holds": meets_criterion([counts])})
    return out


def ablation_table(data_dir: Path = Path("data"), points=None):
    """One row per ablation point and arm published at full length (seed 0): training window and
    test counts (T, Ta, Tr, Ta/T; the lured share in the test)."""
    rows = []
    for pid in points or ablation_points():
        for arm in ABLATION_ARMS:
            c = run_counts(data_dir, ablation_experiment(pid, arm), ABLATION_SEEDS[0], FULL_WINDOW)
            if c is None:
                continue
            train, test = c
            rows.append({"point": pid, "arm": arm, "Tr_train": train.Tr, "TaT_train": train.ta_over_t, "T_test": test.T,
                         "Ta_test": test.Ta, "Tr_test": test.Tr, "TaT_test": test.ta_over_t, "lured_test": test.lured})
    return pd.DataFrame(rows, columns=["point", "arm", "Tr_train", "TaT_train", "T_test", "Ta_test", "Tr_test", "TaT_test",
                                       "lured_test"])


def screen_manifests_sha256(data_dir: Path) -> dict[str, str]:
    """Run folder (relative to ``data_dir``) -> the sha256 of its manifest, for every screen run:
    what the stage-1 selection records it was made from."""
    used = {}
    for p in POINTS:
        for nd in (0, 3):
            for s in SCREEN_SEEDS:
                m = _run_folder(data_dir, screen_name(p.id, nd), s) / MANIFEST
                used[str(m.parent.relative_to(data_dir))] = hashlib.sha256(m.read_bytes()).hexdigest()
    return used
