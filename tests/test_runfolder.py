"""The run folder cannot be corrupted or thrown away: one writer at a time, published runs
read-only, every corrupt file an exit-2 error naming it, a verify that can be trusted."""

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ENV, REPO, replicate_quick
from test_train import SMALL, SMALL_SET, main_cli, wait_for

from replication import rundir, runfiles
from replication.experiments import plan, resolve
from replication.store import verify
from replication.train import prepare_run_dir


@pytest.fixture(scope="module")
def tested_run(tmp_path_factory):
    """A small finished run with 20 test episodes, trained in this process."""
    from replication.evaluate import test_run

    out = tmp_path_factory.mktemp("tested") / "run"
    trainer = prepare_run_dir(resolve("main", 0, 60, SMALL_SET), out, resume=False)
    trainer.train(progress=False)
    test_run(out, 20)
    return out


def copy(run, tmp_path, name="copy"):
    dest = tmp_path / name
    shutil.copytree(run, dest)
    return dest


# ----------------------------------------------------------------------------- one writer
def test_a_second_writer_is_refused_and_the_first_finishes_whole(tmp_path):
    out = tmp_path / "busy"
    cmd = [sys.executable, "-m", "replication", "train", "main", "--episodes", "120", "--out", str(out), "--no-progress", *SMALL]
    first = subprocess.Popen(cmd, cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: (out / runfiles.PROGRESS).exists())
    partial = (out / runfiles.PARTIAL_LOG).stat().st_size
    code, err = main_cli("train", "main", "--episodes", 120, "--out", out, "--no-progress", *SMALL, "--resume")
    assert code == 2 and f"another process (pid {first.pid}) is writing" in err, err
    assert (out / runfiles.PARTIAL_LOG).stat().st_size >= partial  # its log was left alone
    assert first.wait(timeout=300) == 0, first.stderr.read()
    import pandas as pd

    assert len(pd.read_csv(out / runfiles.LOG)) == 120
    assert verify(out) == 0


def test_the_lock_names_its_holder_and_is_released(tmp_path):
    with rundir.lock(tmp_path / "d"):
        with pytest.raises(rundir.RunError, match=r"pid \d+"):
            rundir.lock(tmp_path / "d")
    rundir.lock(tmp_path / "d").release()
    assert not (tmp_path / "d" / runfiles.LOCK).exists()


# ----------------------------------------------------------------------------- published runs
def test_test_refuses_a_tested_run_and_writes_elsewhere_with_out(tested_run, tmp_path):
    run = copy(tested_run, tmp_path)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    code, err = main_cli("test", run, "--episodes", 10)
    assert code == 2 and "already holds its test episodes" in err
    code, err = main_cli("test", run, "--episodes", 10, "--out", tmp_path / "elsewhere")
    assert code == 0, err
    assert json.loads((tmp_path / "elsewhere" / runfiles.TEST_STATS).read_text())["episodes"] == 10
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


def test_render_never_writes_into_the_run(tested_run, tmp_path):
    run = copy(tested_run, tmp_path)
    code, err = main_cli("render", run, "--out", run)
    assert code == 2 and "is the run folder" in err
    for flag, value in (("--episodes", 0), ("--first", -1)):
        code, err = main_cli("render", run, "--out", tmp_path / "r", flag, value)
        assert code == 2 and f"{flag} must be >=" in err, err
    assert verify(run) == 0


# ----------------------------------------------------------------------------- corrupt files
def damage(path: Path, how: str):
    data = path.read_bytes()
    path.write_bytes({"empty": b"", "truncate": data[: len(data) // 2], "garbage": b"{not json"}[how])


@pytest.mark.parametrize("name, how, message", [
    (runfiles.POLICY, "empty", "sha256 does not match"),
    (runfiles.POLICY, "truncate", "sha256 does not match"),
    (runfiles.CONFIG, "garbage", "sha256 does not match"),
    (runfiles.MANIFEST, "truncate", "corrupt manifest"),
    (runfiles.MANIFEST, "empty", "corrupt manifest"),
])
@pytest.mark.parametrize("command", ["test", "render"])
def test_a_corrupt_run_file_is_an_exit_2_error_naming_it(tested_run, tmp_path, name, how, message, command):
    run = copy(tested_run, tmp_path)
    damage(run / name, how)
    code, err = main_cli(command, run, "--out", tmp_path / "o")
    assert code == 2 and str(run / name) in err and message in err, err
    assert err.count("\n") == 1


def test_a_config_that_disagrees_with_the_policy_is_refused(tested_run, tmp_path):
    run = copy(tested_run, tmp_path)
    cfg = json.loads((run / runfiles.CONFIG).read_text())
    cfg["scenario"]["n_deceivers"] = 2
    (run / runfiles.CONFIG).write_text(json.dumps(cfg))
    m = json.loads((run / runfiles.MANIFEST).read_text())  # as if the manifest had been rewritten to match
    m["outputs"][runfiles.CONFIG]["sha256"] = rundir.sha256_file(run / runfiles.CONFIG)
    (run / runfiles.MANIFEST).write_text(json.dumps(m))
    code, err = main_cli("test", run, "--out", tmp_path / "o")
    assert code == 2 and "disagree with" in err, err


def test_load_policy_raises_one_documented_error(tested_run, tmp_path):
    import replication

    run = copy(tested_run, tmp_path)
    assert replication.load_policy(run).agents[0] == "commander_0"
    damage(run / runfiles.POLICY, "truncate")
    with pytest.raises(rundir.RunFileError, match=runfiles.POLICY):
        replication.load_policy(run)


def test_resume_with_a_corrupt_config_is_an_exit_2_error(tmp_path):
    out = tmp_path / "r"
    trainer = prepare_run_dir(resolve("main", 0, 120, SMALL_SET), out, resume=False)
    trainer.lock.release()
    damage(out / runfiles.CONFIG, "garbage")
    code, err = main_cli("train", "main", "--episodes", 120, "--out", out, "--no-progress", *SMALL, "--resume")
    assert code == 2 and str(out / runfiles.CONFIG) in err and "corrupt" in err, err


def test_out_pointing_at_a_file_is_refused(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    code, err = main_cli("train", "main", "--out", f, *SMALL)
    assert code == 2 and "is a file" in err and f.read_text() == "x"


# ----------------------------------------------------------------------------- verify
def test_verify_works_on_one_run_and_on_a_data_folder(tested_run, tmp_path, capsys):
    data = tmp_path / "data"
    data.mkdir()
    run = copy(tested_run, data, "main")
    assert verify(run) == 0
    assert "verified 7 files in 1 run(s)" in capsys.readouterr().out
    assert verify(data) == 1  # no index yet
    assert "index.json: missing" in capsys.readouterr().out
    from replication.store import update_index

    update_index(data, "main")
    assert verify(data) == 0
    assert verify(tmp_path / "nowhere") == 1 and "is not a folder" in capsys.readouterr().err


def test_verify_reports_strays_at_every_level_and_an_edited_manifest(tested_run, tmp_path, capsys):
    from replication.store import update_index

    data = tmp_path / "data"
    copy(tested_run, data / "family", "run")
    update_index(data, "family/run")
    assert verify(data) == 0
    (data / "stray.txt").write_text("x")
    (data / "empty").mkdir()
    (data / "family" / "notes.md").write_text("x")
    m = json.loads((data / "family" / "run" / runfiles.MANIFEST).read_text())
    m["seed"] = 7
    (data / "family" / "run" / runfiles.MANIFEST).write_text(json.dumps(m))
    capsys.readouterr()
    assert verify(data) == 1
    out = capsys.readouterr().out
    for expected in ("stray.txt: stray file", "empty: stray folder", "notes.md: stray file",
                     "seed 7 disagrees with config.json", "edited (its sha256 differs"):
        assert expected in out, expected
    assert "problem(s)" in out.splitlines()[-1]


# ----------------------------------------------------------------------------- replicate
QUICK_PAIR = ["--only", "sweep-nd0", "sweep-nd1", "--jobs", "1"]


@pytest.mark.slow
def test_replicate_stops_with_queued_work_and_resumes_to_the_same_bytes(quick_data, tmp_path):
    """Ctrl-C while one run trains and another waits: replicate says what it does, exits 130
    within seconds, and the next call finishes both runs byte-identical to an uninterrupted plan."""
    proc = subprocess.Popen([sys.executable, "-m", "replication", "replicate", "--quick", *QUICK_PAIR], cwd=tmp_path,
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    work = tmp_path / "scratch" / "quick" / "runs"
    wait_for(lambda: any((work / r).joinpath(runfiles.PROGRESS).exists() for r in ("sweep-nd0", "sweep-nd1")), timeout=120)
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    time.sleep(0.5)  # signals that arrive together are delivered once
    proc.send_signal(signal.SIGINT)  # a second Ctrl-C is handled too
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, out
    assert time.time() - t0 < 30
    assert "stopping: saving checkpoints of" in out and "already stopping" in out and "Traceback" not in out
    again = replicate_quick(tmp_path, *QUICK_PAIR)
    assert again.returncode == 0, again.stdout + again.stderr
    for rid in ("sweep-nd0", "sweep-nd1"):
        for name in runfiles.PUBLISHED["full"]:
            if name != runfiles.MANIFEST:
                assert (tmp_path / "scratch" / "quick" / "data" / rid / name).read_bytes() == (quick_data / rid / name).read_bytes()


@pytest.mark.slow
def test_replicate_plays_only_the_test_episodes_of_a_run_whose_training_finished(quick_plan, tmp_path):
    """A stop during the test phase never throws away the training."""
    cwd, _ = quick_plan
    src = cwd / "scratch" / "quick" / "runs" / "sweep-nd0"
    work = tmp_path / "scratch" / "quick" / "runs" / "sweep-nd0"
    shutil.copytree(src, work)
    (work / runfiles.TEST_LOG).unlink()
    (work / runfiles.TEST_STATS).unlink()
    m = json.loads((work / runfiles.MANIFEST).read_text())
    del m["test"]
    m["outputs"] = {k: v for k, v in m["outputs"].items() if k not in (runfiles.TEST_LOG, runfiles.TEST_STATS)}
    (work / runfiles.MANIFEST).write_text(json.dumps(m))
    policy = (work / runfiles.POLICY).read_bytes()
    proc = replicate_quick(tmp_path, "--only", "sweep-nd0")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "test episodes sweep-nd0" in proc.stdout
    data = tmp_path / "scratch" / "quick" / "data" / "sweep-nd0"
    assert (data / runfiles.POLICY).read_bytes() == policy
    assert (data / runfiles.TEST_LOG).read_bytes() == (cwd / "scratch" / "quick" / "data" / "sweep-nd0" / runfiles.TEST_LOG).read_bytes()


def test_two_replicates_at_once_are_refused(tmp_path):
    runs = tmp_path / "runs"
    with rundir.lock(runs, "set of work folders (another `replicate` is running)"):
        proc = subprocess.run([sys.executable, "-m", "replication", "replicate", "--plan", "sensitivity", "--only",
                               plan("sensitivity")[0].id], cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "another `replicate` is running" in proc.stderr, proc.stdout + proc.stderr


def test_the_seal_holds_whatever_path_names_the_run(tested_run, tmp_path):
    run = copy(tested_run, tmp_path)
    for out in (run, tmp_path / "elsewhere" / ".." / run.name):
        code, err = main_cli("test", run, "--episodes", 5, "--out", out)
        assert code == 2 and "already holds its test episodes" in err, (out, err)
    assert verify(run) == 0


def test_publish_refuses_a_work_folder_that_disagrees_with_its_manifest(tested_run, tmp_path):
    work = copy(tested_run, tmp_path, "work")
    (work / runfiles.TEST_STATS).write_text("{}")
    with pytest.raises(rundir.RunFileError, match="cannot be published"):
        rundir.publish(work, tmp_path / "data" / "run")
    assert not (tmp_path / "data" / "run").exists()


def test_a_failure_under_the_lock_leaves_no_folder_behind(tmp_path, monkeypatch):
    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(rundir, "write_config", full_disk)
    code, err = main_cli("train", "main", "--out", tmp_path / "new", *SMALL)
    assert code == 2 and "No space left on device" in err
    assert not (tmp_path / "new").exists()


def test_resume_of_a_run_that_never_began_starts_it(tmp_path):
    """S01: stopped before anything was written (Ctrl-C while the libraries load): the same command
    with --resume starts the run instead of saying there is none."""
    code, err = main_cli("train", "main", "--episodes", 20, "--out", tmp_path / "new", "--resume", "--test-episodes", 0,
                         *SMALL)
    assert code == 0, err
    assert "holds no run yet; training starts at episode 0" in err and rundir.is_finished(tmp_path / "new")


def test_sigterm_during_the_test_phase_keeps_the_training(tmp_path):
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "replication", "train", "main", "--episodes", "30", "--out", str(out), "--no-progress",
           *SMALL, "--test-episodes", "100000"]
    proc = subprocess.Popen(cmd, cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: (out / runfiles.MANIFEST).exists() and rundir.is_finished(out), timeout=120)
    time.sleep(1.0)  # well into the test episodes
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "the training in" in err and "Traceback" not in err, err
    assert rundir.is_finished(out) and not rundir.is_tested(out) and verify(out) == 0
