"""The headroom study's behaviour measures (paper/headroom.md, part 4), from a replay that must give
the published test log byte for byte."""

import json
import shutil

import pytest

from replication import rundir as R
from replication.behaviour import NEAR, ReplayMismatch, measures


@pytest.fixture(scope="module")
def tested_run(tmp_path_factory):
    from replication.fingerprint import run_recipe

    out = tmp_path_factory.mktemp("behaviour") / "main"
    run_recipe("main", out)
    return out


def test_measures_agree_with_the_published_test_statistics(tested_run):
    m = measures(tested_run)
    stats = json.loads((tested_run / R.TEST_STATS).read_text())
    n = stats["episodes"]
    assert m["episodes"] == n
    assert m["contacts_attackers"] == pytest.approx(1000 * stats["Ta"] / n)
    assert m["contacts_deceivers"] == pytest.approx(1000 * (stats["T"] - stats["Ta"]) / n)
    assert m["Tr_per_1000"] == pytest.approx(1000 * stats["Tr"] / n)
    assert 0 <= m["near_target"] <= 1 and m["dist_attacker"] > 0 and m["dist_deceiver"] > 0


def test_the_replay_must_reproduce_the_published_test_log(tested_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(tested_run, copy)
    rows = R.read_json(copy / R.MANIFEST, "manifest")
    # a test log that is not this policy's (another run's, with its digest recorded): the replay refuses it
    other = tmp_path / "other"
    from replication.fingerprint import run_recipe

    run_recipe("sweep-nd0", other)
    shutil.copy(other / R.TEST_LOG, copy / R.TEST_LOG)
    rows["outputs"][R.TEST_LOG]["sha256"] = R.sha256_file(copy / R.TEST_LOG)
    (copy / R.MANIFEST).write_text(json.dumps(rows))
    with pytest.raises(ReplayMismatch, match="differ from"):
        measures(copy)


def test_a_test_log_that_fails_its_digest_is_refused(tested_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(tested_run, copy)
    data = bytearray((copy / R.TEST_LOG).read_bytes())
    data[-5] ^= 1
    (copy / R.TEST_LOG).write_bytes(bytes(data))
    with pytest.raises(R.RunFileError, match="sha256 does not match"):
        measures(copy)


def test_the_replay_batches_as_the_test_phase_does():
    import inspect

    from replication.behaviour import TEST_BATCH
    from replication.rollout import play

    assert inspect.signature(play).parameters["n_worlds"].default == TEST_BATCH
    assert NEAR == 0.3  # paper/headroom.md, part 4
