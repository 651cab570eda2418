"""The headroom study's behaviour measures (paper/headroom.md, part 4), from a replay that must give
the published test log byte for byte."""

import gzip
import json
import shutil

import pytest

from replication import rundir, runfiles
from replication.runfiles import BEHAVIOUR
from replication.studies.headroom.behaviour import NEAR, ReplayMismatch, measures


@pytest.fixture(scope="module")
def tested_run(tmp_path_factory):
    from replication.fingerprint import run_recipe

    out = tmp_path_factory.mktemp("behaviour") / "main"
    run_recipe("main", out)
    return out


def test_measures_agree_with_the_published_test_statistics(tested_run):
    m = measures(tested_run)
    stats = json.loads((tested_run / runfiles.TEST_STATS).read_text())
    n = stats["episodes"]
    assert m["episodes"] == n
    assert m["contacts_attackers"] == pytest.approx(1000 * stats["Ta"] / n)
    assert m["contacts_deceivers"] == pytest.approx(1000 * (stats["T"] - stats["Ta"]) / n)
    assert m["Tr_per_1000"] == pytest.approx(1000 * stats["Tr"] / n)
    assert 0 <= m["near_target"] <= 1 and m["dist_attacker"] > 0 and m["dist_deceiver"] > 0


def test_the_replay_must_reproduce_the_published_test_log(tested_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(tested_run, copy)
    rows = rundir.read_json(copy / runfiles.MANIFEST, "manifest")
    # a test log that is not this policy's (another run's, with its digest recorded): the replay refuses it
    other = tmp_path / "other"
    from replication.fingerprint import run_recipe

    run_recipe("sweep-nd0", other)
    shutil.copy(other / runfiles.TEST_LOG, copy / runfiles.TEST_LOG)
    rows["outputs"][runfiles.TEST_LOG]["sha256"] = rundir.sha256_file(copy / runfiles.TEST_LOG)
    (copy / runfiles.MANIFEST).write_text(json.dumps(rows))
    with pytest.raises(ReplayMismatch, match="differ from"):
        measures(copy)


def test_a_test_log_that_fails_its_digest_is_refused(tested_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(tested_run, copy)
    data = bytearray((copy / runfiles.TEST_LOG).read_bytes())
    data[-5] ^= 1
    (copy / runfiles.TEST_LOG).write_bytes(bytes(data))
    with pytest.raises(rundir.RunFileError, match="sha256 does not match"):
        measures(copy)


def test_the_replay_batches_as_the_test_phase_does():
    import inspect

    from replication.rollout import play
    from replication.studies.headroom.behaviour import TEST_BATCH

    assert inspect.signature(play).parameters["n_worlds"].default == TEST_BATCH
    assert NEAR == 0.3  # paper/headroom.md, part 4


def test_the_studys_file_of_measures_is_made_once_per_run_and_checked(tested_run, tmp_path):
    from replication.studies.headroom import behaviour as B
    from replication.studies.headroom.design import arm_name

    data = tmp_path / "data"
    folder = data / "headroom" / f"{arm_name('still')}-s0"  # a run where the study publishes one
    shutil.copytree(tested_run, folder)
    first = B.update(data, progress=False)
    assert list(first["runs"]) == [f"headroom/{arm_name('still')}-s0"]
    entry = first["runs"][f"headroom/{arm_name('still')}-s0"]
    assert entry["source"] == B.source_digest(folder) and entry["episodes"] == 20
    assert B.update(data, progress=False) == B.read_file(data / BEHAVIOUR)  # nothing new: the same file
    text = (data / BEHAVIOUR).read_text().replace('"episodes": 20', '"episodes": 21')
    (data / BEHAVIOUR).write_text(text)
    with pytest.raises(ValueError, match="sha256 does not match"):
        B.read_file(data / BEHAVIOUR)


def test_a_run_made_on_another_platform_waits_for_one_of_its_own(tested_run, tmp_path):
    from replication.studies.headroom import behaviour as B
    from replication.studies.headroom.design import arm_name

    data = tmp_path / "data"
    folder = data / "headroom" / f"{arm_name('none')}-s1"
    shutil.copytree(tested_run, folder)
    manifest = json.loads((folder / runfiles.MANIFEST).read_text())
    manifest["numeric_platform"]["cpu_vendor"] = "SomeOtherVendor"
    (folder / runfiles.MANIFEST).write_text(json.dumps(manifest))
    rec = B.update(data, progress=False)
    key = f"headroom/{arm_name('none')}-s1"
    assert list(rec["not_replayed"]) == [key]
    # the published files still give the logged measures, and nothing a replay would give
    assert rec["runs"][key]["contacts_attackers"] == B.logged_measures(tested_run)["contacts_attackers"]
    assert not set(B.REPLAYED) & set(rec["runs"][key]) and "replayed_on" not in rec["runs"][key]
    assert B.update(data, progress=False) == rec  # nothing new: the same record, the run still waiting


def test_a_run_not_replayed_is_replayed_on_a_machine_of_its_platform(tested_run, tmp_path, monkeypatch):
    """The same manifest, read first where the run's platform is not this machine's, then where it is."""
    from replication.studies.headroom import behaviour as B
    from replication.studies.headroom.design import arm_name

    data = tmp_path / "data"
    folder = data / "headroom" / f"{arm_name('none')}-s1"
    shutil.copytree(tested_run, folder)
    key = f"headroom/{arm_name('none')}-s1"
    real = B.platform_id
    monkeypatch.setattr(B, "platform_id", lambda *p: real(*p) if p else "x86_64-another-machine")
    assert list(B.update(data, progress=False)["not_replayed"]) == [key]
    monkeypatch.setattr(B, "platform_id", real)
    rec = B.update(data, progress=False)
    assert rec["not_replayed"] == {} and rec["runs"][key] == {"source": B.source_digest(folder), **B.measures(tested_run),
                                                             "replayed_on": real(), "code_version": rec["runs"][key]["code_version"]}


def test_the_logged_measures_are_those_the_replay_reproduces(tested_run):
    """A replayed run's logged measures are the published files' and the replay's alike: the replay
    must give the published test log byte for byte."""
    from replication.studies.headroom import behaviour as B

    logged = B.logged_measures(tested_run)
    assert set(logged) & set(B.REPLAYED) == set() and set(B.measures(tested_run)) == set(logged) | set(B.REPLAYED)


def test_a_test_reach_file_that_fails_its_digest_is_refused(tested_run, tmp_path):
    from replication.studies.headroom import behaviour as B

    copy = tmp_path / "run"
    shutil.copytree(tested_run, copy)
    text = gzip.decompress((copy / runfiles.TEST_REACH).read_bytes()).replace(b"\n0,", b"\n9,", 1)
    (copy / runfiles.TEST_REACH).write_bytes(gzip.compress(text))
    with pytest.raises(rundir.RunFileError, match="test_reach.*sha256 does not match"):
        B.logged_measures(copy)


def test_the_committed_measures_cover_every_study_run_in_data():
    """data/headroom-behaviour.json is rebuilt when a run of the study lands (its sources are the
    manifests in data/), and REPORT names any run it lacks."""
    from replication.dataview import DataView
    from replication.provenance import REPO_DIR
    from replication.studies.headroom import behaviour as B
    from replication.studies.headroom.report import behaviour_lines

    data = REPO_DIR / "data"
    record = B.read_file(data / BEHAVIOUR)
    sources = {f: B.source_digest(data / f) for f in B.study_folders(data)}
    assert B.unmeasured(record, sources) == []
    assert set(record["runs"]) == set(B.study_folders(data))
    stale = {**record, "runs": dict(list(record["runs"].items())[1:])}  # one run's entry gone
    assert B.unmeasured(stale, sources) == [next(iter(record["runs"]))]
    assert not any("Not measured yet" in line for line in behaviour_lines(DataView(data)))
