"""The headroom study's runs read from data/: per experiment of the study and seed, test Tr and
Ta/T (per 1,000 test episodes) and Tr in the last 1,000 training episodes, from the runs' test
statistics and compact logs, through one DataView (each file read once, checked against its
manifest)."""

from __future__ import annotations

from replication.counts import test_counts
from replication.dataview import DataView
from replication.runfiles import TEST_STATS
from replication.studies.headroom import design
from replication.studies.sensitivity.design import FULL_WINDOW


def study_runs(view: DataView) -> dict[str, dict[int, dict]]:
    """experiment -> seed -> {"test_Tr", "test_Ta_over_T", "train_Tr"} for the full-length runs data/ holds."""
    out: dict[str, dict[int, dict]] = {}
    for name, *_ in design.experiments():
        for seed in design.STUDY_SEEDS:
            got = view.counts(name, seed, FULL_WINDOW)  # None unless published at full length
            if got is None:
                continue
            train, test = got
            out.setdefault(name, {})[seed] = {"test_Tr": test.Tr, "test_Ta_over_T": test.ta_over_t, "train_Tr": train.Tr}
    return out


def progress(runs: dict[str, dict[int, dict]]) -> tuple[int, int]:
    """(runs data/ holds, runs the study plans) for ``study_runs``'s result."""
    return sum(len(v) for v in runs.values()), len(design.experiments()) * len(design.STUDY_SEEDS)


def highest_test_tr(view: DataView) -> tuple[float, str]:
    """The highest test Tr per 1,000 episodes of any run in data/ whose world has the paper's geometry
    and physics, and its run (folder). Every study's scene options (N_d, rewards, still deceivers,
    hidden roles) keep those; the fault runs (data/power/: a changed target radius among them) do
    not, and they and the short reference ensembles (data/ensemble/) are left out."""
    def compute():
        best = (float("-inf"), "")
        for folder in view.index():
            if folder.split("/")[0] not in ("power", "ensemble") and TEST_STATS in view.outputs(folder):
                best = max(best, (test_counts(view.test_stats(folder)).Tr, folder))
        return best

    return view.derived(("highest test Tr",), compute)
