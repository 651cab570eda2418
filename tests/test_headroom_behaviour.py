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


def _study_copy(tested_run, data, vendor=None, foreign_log=None):
    """The tested run as the study's no-reward arm at seed 1 under ``data``; its manifest says
    ``vendor`` made it, and its test log is ``foreign_log``'s (with that digest recorded), if given."""
    from replication.studies.headroom.design import arm_name

    folder = data / "headroom" / f"{arm_name('none')}-s1"
    shutil.copytree(tested_run, folder)
    manifest = json.loads((folder / runfiles.MANIFEST).read_text())
    if vendor:
        manifest["numeric_platform"]["cpu_vendor"] = vendor
    if foreign_log:
        shutil.copy(foreign_log / runfiles.TEST_LOG, folder / runfiles.TEST_LOG)
        manifest["outputs"][runfiles.TEST_LOG]["sha256"] = rundir.sha256_file(folder / runfiles.TEST_LOG)
    (folder / runfiles.MANIFEST).write_text(json.dumps(manifest))
    return folder, f"headroom/{arm_name('none')}-s1"


@pytest.fixture(scope="module")
def other_run(tmp_path_factory):
    from replication.fingerprint import run_recipe

    out = tmp_path_factory.mktemp("behaviour") / "sweep-nd0"
    run_recipe("sweep-nd0", out)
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


def test_the_replay_must_reproduce_the_published_test_log(tested_run, other_run, tmp_path):
    # a test log that is not this policy's (another run's, with its digest recorded): the replay refuses it
    copy, _ = _study_copy(tested_run, tmp_path, foreign_log=other_run)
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


def test_a_run_from_another_platform_is_replayed_where_its_replay_gives_its_test_log(tested_run, tmp_path):
    """The platform's name is not what decides (paper/headroom.md, amendment of 2026-12-22 (d)): a run
    said to be made elsewhere whose replay here gives its test log byte for byte is measured here."""
    from replication.studies.headroom import behaviour as B

    data = tmp_path / "data"
    folder, key = _study_copy(tested_run, data, vendor="SomeOtherVendor")
    rec = B.update(data, progress=False)
    assert rec["not_replayed"] == {} and rec["runs"][key]["replayed_on"] == B.platform_id()
    assert rec["runs"][key] == {"source": B.source_digest(folder), **B.measures(tested_run),
                                "replayed_on": B.platform_id(), "code_version": rec["runs"][key]["code_version"]}


def test_a_run_whose_replay_differs_waits_if_made_elsewhere_and_is_an_error_if_made_here(tested_run, other_run, tmp_path):
    from replication.studies.headroom import behaviour as B

    data = tmp_path / "elsewhere"
    folder, key = _study_copy(tested_run, data, vendor="SomeOtherVendor", foreign_log=other_run)
    rec = B.update(data, progress=False)
    made = B.platform_id(json.loads((folder / runfiles.MANIFEST).read_text())["numeric_platform"])
    assert rec["not_replayed"] == {key: {"made_on": made, "tried_on": B.platform_id()}}
    # the published files still give the logged measures, and nothing a replay would give
    assert rec["runs"][key]["contacts_attackers"] == B.logged_measures(folder)["contacts_attackers"]
    assert not set(B.REPLAYED) & set(rec["runs"][key]) and "replayed_on" not in rec["runs"][key]
    assert B.update(data, progress=False) == rec  # tried again, still waiting: the same record
    here = tmp_path / "here"
    _study_copy(tested_run, here, foreign_log=other_run)
    with pytest.raises(ReplayMismatch, match="differ from"):
        B.update(here, progress=False)


def test_a_run_not_replayed_is_replayed_once_a_replay_reproduces_it(tested_run, tmp_path, monkeypatch):
    """The same manifest, tried first where its replay differs, then where it reproduces."""
    from replication.studies.headroom import behaviour as B

    data = tmp_path / "data"
    folder, key = _study_copy(tested_run, data, vendor="SomeOtherVendor")
    real = B.replayed_measures

    def differs(run_dir):
        raise ReplayMismatch(f"{run_dir}: the replayed test episodes differ from {runfiles.TEST_LOG}")

    monkeypatch.setattr(B, "replayed_measures", differs)
    assert list(B.update(data, progress=False)["not_replayed"]) == [key]
    monkeypatch.setattr(B, "replayed_measures", real)
    rec = B.update(data, progress=False)
    assert rec["not_replayed"] == {} and rec["runs"][key] == {"source": B.source_digest(folder), **B.measures(tested_run),
                                                             "replayed_on": B.platform_id(),
                                                             "code_version": rec["runs"][key]["code_version"]}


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
    # every run still waiting is named, with where it was made and where its replay was tried
    waiting = [line for line in behaviour_lines(DataView(data)) if line.startswith("Not replayed: ")]
    assert len(waiting) == (1 if record["not_replayed"] else 0)
    for folder, w in record["not_replayed"].items():
        assert folder in waiting[0] and f"made on `{w['made_on']}`, whose replay on `{w['tried_on']}`" in waiting[0]
    # a run with replayed measures has them all, and says where it was replayed
    for folder, entry in record["runs"].items():
        assert (folder in record["not_replayed"]) == ("replayed_on" not in entry) == (not set(B.REPLAYED) <= set(entry))
