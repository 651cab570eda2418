"""The headroom study's runs read from data/: per experiment of the study and seed, test Tr and
Ta/T (per 1,000 test episodes) and Tr in the last 1,000 training episodes, from the runs' test
statistics and compact logs, through one DataView (each file read once, checked against its
manifest)."""

from __future__ import annotations

from replication.counts import test_counts, window_counts
from replication.dataview import DataView
from replication.experiments import EXPERIMENTS
from replication.studies.headroom import design
from replication.studies.sensitivity.design import FULL_WINDOW


def study_runs(view: DataView) -> dict[str, dict[int, dict]]:
    """experiment -> seed -> {"test_Tr", "test_Ta_over_T", "train_Tr"} for the full-length runs data/ holds."""
    out: dict[str, dict[int, dict]] = {}
    for name, *_ in design.experiments():
        for seed in design.STUDY_SEEDS:
            folder = view.folder(name, seed)
            if not view.has(folder):
                continue
            episodes = view.config(folder)["episodes"]
            if episodes != EXPERIMENTS[name].episodes:  # a reduced-length run is not part of the study
                continue
            train = window_counts(view.compact_log(folder), FULL_WINDOW, episodes)
            test = test_counts(view.test_stats(folder))
            out.setdefault(name, {})[seed] = {"test_Tr": test.Tr, "test_Ta_over_T": test.ta_over_t, "train_Tr": train.Tr}
    return out
