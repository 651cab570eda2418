"""Pinned learning curves of short runs (pytest-regressions), main and controlled settings, per
numeric platform.

Each run trains 400 episodes with learning from the 41st episode on (learning_starts = 1,000
transitions, batch 128), and the per-100-episode sums of T, Ta, Tr and of each role's return are
compared with the fixture of this numeric platform (tests/test_regression/<platform id>/*.csv;
replication.numerics.platform_id).

Tolerances: counts are integers and must match exactly; returns are sums of per-episode values
logged with 6 significant digits, so they are compared to rtol 1e-6. Learning amplifies the last
bit of rounding, so a curve holds on one numeric platform only. On a platform without fixtures,
the reference curves are computed on the machine at hand with the reference commit's own code
(data/certified.json's ``reference_commit``, in a git worktree), cached outside the repository
(replication.fingerprint.cache_dir), and the current code's curves must equal them. The test never
skips for the platform; without git history it fails and says why.
"""

import json
from pathlib import Path

import pandas as pd
import pytest

from replication import fingerprint as F
from replication.experiments import resolve
from replication.numerics import platform_id
from replication.provenance import certificates
from replication.runfiles import LOG
from replication.train import prepare_run_dir

HERE = Path(__file__).resolve().parent / "test_regression"
EPISODES = 400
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


def fixture_path(experiment: str, pid: str | None = None) -> Path:
    return HERE / (pid or platform_id()) / f"test_short_run_curves_are_pinned_{experiment}_.csv"


def reference_curves(experiment: str, tmp_path: Path) -> Path:
    """This platform's fixture, or the curves of the reference commit's code on this machine (cached)."""
    path = fixture_path(experiment)
    if path.exists():
        return path
    commit = certificates()[F.REFERENCE_COMMIT_KEY]
    cached = F.cache_dir() / "regression" / platform_id() / commit / path.name
    if not cached.exists():
        argv = [experiment, "--seed", "0", "--episodes", str(EPISODES), *[a for k, v in SETTINGS.items() for a in ("--set", f"{k}={v}")]]
        try:
            run = F.train_at_commit(commit, argv, tmp_path / "reference")
        except F.NoReference as err:
            pytest.fail(f"platform {platform_id()} has no fixtures in {HERE}, and {err}")
        cached.parent.mkdir(parents=True, exist_ok=True)
        curves(pd.read_csv(run / LOG)).to_csv(cached, float_format="%.17g")  # the fixtures' layout
    return cached


@pytest.mark.parametrize("experiment", ["main", "control"])
def test_short_run_curves_are_pinned(experiment, tmp_path, dataframe_regression):
    reference = reference_curves(experiment, tmp_path)
    cfg = resolve(experiment, 0, EPISODES, SETTINGS)
    trainer = prepare_run_dir(cfg, tmp_path / "run", resume=False)
    trainer.train(progress=False)
    assert trainer.learner.updates == 91  # (10,000 - 1,000) transitions / 100 + 1
    table = curves(pd.read_csv(tmp_path / "run" / LOG))
    tol = {c: {"rtol": 1e-6, "atol": 1e-6} for c in table.columns if c.startswith("return_")}
    tol.update({c: {"rtol": 0.0, "atol": 0.0} for c in ("block_end", "T", "Ta", "Tr")})
    dataframe_regression.check(table, fullpath=reference, tolerances=tol)


def test_the_platform_that_made_data_has_fixtures():
    made = {platform_id(json.loads(m.read_text())["numeric_platform"])
            for m in (HERE.parents[1] / "data").rglob("manifest.json")}
    assert all(fixture_path(e, pid).exists() for pid in made for e in ("main", "control"))
