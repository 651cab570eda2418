"""Pinned learning curves of short runs (pytest-regressions), main and controlled settings.

Each run trains 400 episodes with learning from the 41st episode on (learning_starts = 1,000
transitions, batch 128), and the per-100-episode sums of T, Ta, Tr and of each role's return are
compared with the fixture beside this file (tests/test_regression/*.csv).

Tolerances: counts are integers and must match exactly; returns are sums of per-episode values
logged with 6 significant digits, so they are compared to rtol 1e-6. On one machine a run is
bit-identical (tests/test_train.py); the fixtures were made on an x86-64 CPU with AVX-512, and on
another instruction set torch's kernels may round differently, which an RL run amplifies: there the
fixtures are expected to fail, and are regenerated on purpose with --force-regen, in a commit of
their own.
"""

import pandas as pd
import pytest

from replication.experiments import resolve
from replication.rundir import LOG
from replication.train import prepare_run_dir

SETTINGS = {"n_worlds": 20, "learning_starts": 1000, "batch_size": 128, "buffer_size": 20_000, "checkpoint_every": 10**6}
ROLES = ("commander", "guardian", "attacker", "deceiver")


def curves(log: pd.DataFrame) -> pd.DataFrame:
    out = pd.DataFrame({"block_end": (log["episode"] // 100 + 1) * 100})
    for k in ("T", "Ta", "Tr"):
        out[k] = log[k]
    for role in ROLES:
        cols = [c for c in log.columns if c.startswith(f"return/{role}_")]
        out[f"return_{role}"] = log[cols].sum(axis=1)
    return out.groupby("block_end", as_index=False).sum()


@pytest.mark.parametrize("experiment", ["main", "control"])
def test_short_run_curves_are_pinned(experiment, tmp_path, dataframe_regression):
    cfg = resolve(experiment, 0, 400, SETTINGS)
    trainer = prepare_run_dir(cfg, tmp_path / "run", resume=False)
    trainer.train(progress=False)
    assert trainer.learner.updates == 91  # (10,000 - 1,000) transitions / 100 + 1
    table = curves(pd.read_csv(tmp_path / "run" / LOG))
    tol = {c: {"rtol": 1e-6, "atol": 1e-6} for c in table.columns if c.startswith("return_")}
    tol.update({c: {"rtol": 0.0, "atol": 0.0} for c in ("block_end", "T", "Ta", "Tr")})
    dataframe_regression.check(table, tolerances=tol)
