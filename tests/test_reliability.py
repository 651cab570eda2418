"""Faults found by probing the command line: each test fails on the code before its fix.

Every run here is tiny (10 worlds, 20 to 40 episodes) and trained in this process, so the whole
file takes seconds; published runs are copied from data/ into a temporary folder, never edited."""

import contextlib
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from replication import rundir, runfiles
from replication.experiments import resolve
from replication.provenance import sha256_file
from replication.store import verify
from replication.train import Interrupted, prepare_run_dir

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
PILOT = REPO / "data" / "pilot-main-s1000-20k"
TINY = {"n_worlds": 10, "checkpoint_every": 100, "learning_starts": 2500, "batch_size": 256, "buffer_size": 20000}
TINY_SET = [a for k, v in TINY.items() for a in ("--set", f"{k}={v}")]
# updates from episode 10 on (250 transitions), one round per 50 steps: divergence can show
LEARNING = {"n_worlds": 10, "checkpoint_every": 100, "learning_starts": 250, "batch_size": 32, "buffer_size": 1000,
            "update_every": 50}


def main_cli(*args):
    """The command line in this process: (exit status, stderr)."""
    from replication.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main([str(a) for a in args])
    return code, err.getvalue()


def one_line_error(err: str) -> bool:
    return err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def train_tiny(out: Path, episodes: int = 20, settings=TINY, stop_at: int | None = None):
    """A tiny run of main trained here; with ``stop_at``, stopped there (a checkpoint is saved)."""
    trainer = prepare_run_dir(resolve("main", 0, episodes, settings), out, resume=False)
    if stop_at is not None:
        real = trainer.learner.run_batch

        def batch_then_stop():
            stats = real()
            trainer.stop_requested = trainer.episode >= stop_at
            return stats

        trainer.learner.run_batch = batch_then_stop
        with pytest.raises(Interrupted):
            trainer.train(progress=False)
    else:
        trainer.train(progress=False)
    return out


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A tiny finished run whose test episodes were not played."""
    return train_tiny(tmp_path_factory.mktemp("finished") / "run")


@pytest.fixture(scope="module")
def tested(finished, tmp_path_factory):
    from replication.evaluate import test_run

    run = tmp_path_factory.mktemp("tested") / "run"
    shutil.copytree(finished, run)
    test_run(run, 5)
    return run


@pytest.fixture
def data_copy(tmp_path):
    """A data folder holding a copy of one published run, its index.json and certified.json."""
    data = tmp_path / "data"
    shutil.copytree(PILOT, data / PILOT.name)
    shutil.copy2(REPO / "data" / "certified.json", data / "certified.json")
    (data / "index.json").write_text(json.dumps({PILOT.name: sha256_file(data / PILOT.name / runfiles.MANIFEST)}))
    return data


def copy(run: Path, tmp_path: Path, name: str = "copy") -> Path:
    shutil.copytree(run, tmp_path / name)
    return tmp_path / name


# ----------------------------------------------------------------- 1. verify covers certified.json
def test_verify_fails_naming_a_damaged_certified_json(data_copy, capsys):
    assert verify(data_copy) == 0
    cert = data_copy / "certified.json"
    raw = cert.read_bytes()
    code_version = json.loads((data_copy / PILOT.name / runfiles.MANIFEST).read_text())["code_version"]
    positions = {"opening brace": 0, "a key": raw.index(b'"code_versions"') + 3,
                 "a certified code version": raw.index(code_version.encode()) + 5,
                 "a fingerprint": raw.index(b'"fingerprint": "') + 20, "a separator": raw.index(b'": ')}
    for what, pos in positions.items():
        damaged = bytearray(raw)
        damaged[pos] ^= 0x40
        cert.write_bytes(bytes(damaged))
        capsys.readouterr()
        assert verify(data_copy) == 1, what
        assert f"MISMATCH {cert}" in capsys.readouterr().out, what
    cert.write_bytes(raw)
    (data_copy / "index.json").write_text("[1, 2]")
    assert verify(data_copy) == 1
    assert "index.json: corrupt" in capsys.readouterr().out


def test_replicate_refuses_in_one_line_when_certified_json_is_unreadable(data_copy, tmp_path, monkeypatch):
    from replication import replicate as RP

    fake_repo = tmp_path / "repo"
    (fake_repo / "data").mkdir(parents=True)
    (fake_repo / "data" / "certified.json").write_text('{"code_versions": {')
    monkeypatch.setattr(RP, "REPO_DIR", fake_repo)
    monkeypatch.chdir(tmp_path)
    code, err = main_cli("replicate", "--dry-run", "--data", data_copy, "--only", "main")
    assert code == 2 and one_line_error(err) and "certified.json" in err, err


def test_replicate_dry_run_calls_a_corrupt_run_corrupt_not_current(data_copy, capsys):
    """One flipped byte in a published file: the dry run names it and exits 1, and the full run
    trains nothing over it."""
    log = data_copy / PILOT.name / runfiles.LOG
    raw = bytearray(log.read_bytes())
    raw[len(raw) // 2] ^= 1
    log.write_bytes(bytes(raw))
    for extra in (["--dry-run"], []):
        code, err = main_cli("replicate", *extra, "--data", data_copy, "--plan", "pilot", "--only", PILOT.name)
        assert code == 1 and "disagree with their manifests" in err and f"git checkout -- {data_copy / PILOT.name}" in err


# ----------------------------------------------------------------- 2. edited checkpoint metadata
@pytest.mark.parametrize("key, change", [("log_bytes", lambda v: v - 1), ("episode", lambda v: v + 10)])
def test_an_edited_checkpoint_meta_is_refused_on_resume(tmp_path, key, change):
    out = train_tiny(tmp_path / "run", episodes=40, stop_at=20)
    meta_path = out / runfiles.CKPT / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta[key] = change(meta[key])
    meta_path.write_text(json.dumps(meta))
    code, err = main_cli("train", "main", "--episodes", 40, "--out", out, "--no-progress", *TINY_SET, "--resume")
    assert code == 2 and one_line_error(err) and "meta.json" in err, err
    # without its digest (as written before the digest existed) the edit is still caught
    meta.pop(rundir.META_DIGEST)
    meta_path.write_text(json.dumps(meta))
    code, err = main_cli("train", "main", "--episodes", 40, "--out", out, "--no-progress", *TINY_SET, "--resume")
    assert code == 2 and one_line_error(err) and "meta.json" in err, err


def test_a_checkpoint_without_the_digest_still_resumes(tmp_path):
    out = train_tiny(tmp_path / "run", episodes=40, stop_at=20)
    meta_path = out / runfiles.CKPT / "meta.json"
    meta = json.loads(meta_path.read_text())
    assert meta["format"] == rundir.CKPT_FORMAT and rundir.META_DIGEST in meta
    meta.pop(rundir.META_DIGEST)
    meta_path.write_text(json.dumps(meta))
    trainer = prepare_run_dir(resolve("main", 0, 40, TINY), out, resume=True)
    assert trainer.episode == 20
    trainer.train(progress=False)
    assert rundir.is_finished(out) and verify(out) == 0


# ----------------------------------------------------------------- 3. test/render --out into runs
def test_test_and_render_refuse_an_out_in_a_run_or_data_folder(finished, data_copy, tmp_path):
    published = data_copy / PILOT.name
    unfinished = train_tiny(tmp_path / "unfinished", episodes=40, stop_at=20)
    (tmp_path / "link").symlink_to(published)
    before = {d: snapshot(d) for d in (data_copy, unfinished, finished)}
    outs = [published, tmp_path / "nowhere" / ".." / "data" / PILOT.name, tmp_path / "link", tmp_path / "link" / "sub",
            data_copy / "new-folder", unfinished, unfinished / "sub", finished]
    for command in ("test", "render"):
        for out in outs:
            run = finished if out != finished else published
            code, err = main_cli(command, run, "--episodes", 2, "--out", out)
            assert code == 2 and one_line_error(err), (command, out, err)
    assert not (data_copy / "new-folder").exists() and not (unfinished / "sub").exists()
    assert {d: snapshot(d) for d in (data_copy, unfinished, finished)} == before


def test_the_already_tested_check_runs_under_the_lock(finished, tmp_path, monkeypatch):
    """Two `test` commands on one run: the second must see the first's test episodes, so the
    check that the run is not yet tested happens while the lock is held."""
    from replication import evaluate as E

    run = copy(finished, tmp_path)
    held = {"now": False, "checked_unlocked": False}
    real_lock, real_tested = rundir.lock, rundir.is_tested

    @contextlib.contextmanager
    def watched_lock(folder, what="run folder"):
        with real_lock(folder, what) as lk:
            held["now"] = True
            try:
                yield lk
            finally:
                held["now"] = False

    def watched_is_tested(d):
        held["checked_unlocked"] |= not held["now"]
        return real_tested(d)

    monkeypatch.setattr(rundir, "lock", watched_lock)
    monkeypatch.setattr(rundir, "is_tested", watched_is_tested)
    E.test_run(run, 3)
    with pytest.raises(rundir.RunError, match="already holds its test episodes"):
        E.test_run(run, 3)
    assert not held["checked_unlocked"]


# ----------------------------------------------------------------- 4. a stray .lock
def test_a_stray_lock_and_other_files_are_left_untouched(tmp_path):
    folder = tmp_path / "p"
    folder.mkdir()
    (folder / runfiles.LOCK).write_text("not ours\n")
    (folder / "notes.txt").write_text("keep me\n")
    before = snapshot(folder)
    code, err = main_cli("train", "main", "--episodes", 20, "--out", folder, "--no-progress", *TINY_SET)
    assert code == 2 and "is not empty" in err, err
    assert snapshot(folder) == before
    (folder / "notes.txt").unlink()  # a .lock alone that no run of ours wrote (it holds no pid)
    code, err = main_cli("train", "main", "--episodes", 20, "--out", folder, "--no-progress", *TINY_SET)
    assert code == 2 and "is not empty" in err, err
    assert snapshot(folder) == {runfiles.LOCK: b"not ours\n"}


def test_a_lock_that_a_killed_run_left_is_taken_over_and_removed_when_done(tmp_path):
    folder = tmp_path / "p"
    folder.mkdir()
    (folder / runfiles.LOCK).write_text("999999999\n")
    train_tiny(folder)
    assert rundir.is_finished(folder) and verify(folder) == 0 and not (folder / runfiles.LOCK).exists()


# ----------------------------------------------------------------- 5. settings checked first
@pytest.mark.parametrize("settings, named", [
    (["adam_beta1=1.0"], "adam_beta1"), (["adam_beta1=-0.1"], "adam_beta1"), (["adam_beta2=1.5"], "adam_beta2"),
    (["grad_clip=0"], "grad_clip"), (["grad_clip=-1"], "grad_clip"), (["lr=1e6"], "lr"),
    (["n_worlds=200", "buffer_size=2500"], "n_worlds"), (["hidden=1000000"], "memory"),
    (["buffer_size=10000000000000"], "memory")])
def test_bad_settings_exit_2_in_one_line_and_write_nothing(tmp_path, settings, named):
    out = tmp_path / "run"
    code, err = main_cli("train", "main", "--episodes", 200, "--out", out, "--no-progress", *TINY_SET,
                         *[a for s in settings for a in ("--set", s)])
    assert code == 2 and one_line_error(err) and named in err, err
    assert not out.exists()


def test_a_failure_before_the_first_checkpoint_leaves_the_folder_startable(tmp_path, monkeypatch):
    from replication.learner import Learner

    def broken(self):
        raise OSError(28, "No space left on device", str(out / runfiles.PARTIAL_LOG))

    out = tmp_path / "run"
    monkeypatch.setattr(Learner, "run_batch", broken)
    code, err = main_cli("train", "main", "--episodes", 20, "--out", out, "--no-progress", *TINY_SET)
    assert code == 2 and one_line_error(err) and f"{out / runfiles.PARTIAL_LOG}: No space left on device" in err, err
    assert not out.exists()


# ----------------------------------------------------------------- 6. divergence
def test_non_finite_losses_stop_the_run_naming_the_episodes(tmp_path, monkeypatch):
    import torch

    from replication.maddpg import MADDPG

    real = MADDPG.update
    calls = {"n": 0}

    def poisoned(self, *args, **kwargs):
        out = real(self, *args, **kwargs)
        calls["n"] += 1
        if calls["n"] == 3:  # the 4th round's losses are NaN
            with torch.no_grad():
                self.critic[0].fill_(float("nan"))
        return out

    monkeypatch.setattr(MADDPG, "update", poisoned)
    out = tmp_path / "run"
    code, err = main_cli("train", "main", "--episodes", 40, "--out", out, "--no-progress",
                         *[a for k, v in LEARNING.items() for a in ("--set", f"{k}={v}")])
    assert code == 2 and one_line_error(err), err
    assert "diverged at episodes 10-19" in err and "update round 4" in err, err
    assert not (out / runfiles.LOG).exists()


# ----------------------------------------------------------------- 7. signals
def test_sigterm_during_the_test_command_exits_130_promptly(finished, tmp_path):
    dest = tmp_path / "t"
    proc = subprocess.Popen([sys.executable, "-m", "replication", "test", str(finished), "--episodes", "1000000",
                             "--out", str(dest)], cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    t0 = time.time()
    while not (dest / runfiles.LOCK).exists():
        assert proc.poll() is None and time.time() - t0 < 120
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    t1 = time.time()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip() == "interrupted", err
    assert time.time() - t1 < 10
    assert not (dest / runfiles.LOCK).exists()


@pytest.mark.parametrize("module", ["replication.env", "replication.rundir"])
def test_sigint_while_the_libraries_load_prints_one_line(module):
    """Ctrl-C while ``module`` is being imported (at start-up, or as the command begins)."""
    # Python leaves SIGINT ignored when it starts with SIGINT ignored (as a background job of a
    # non-interactive shell does); a terminal's Ctrl-C meets the default handler, so install it.
    code = ("import builtins, os, runpy, signal, sys\n"
            "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
            "real = builtins.__import__\n"
            "def imp(name, *a, **k):\n"
            f"    if name == {module!r} or name.startswith({module + '.'!r}):\n"
            "        builtins.__import__ = real\n"
            "        os.kill(os.getpid(), signal.SIGINT)\n"
            "    return real(name, *a, **k)\n"
            "builtins.__import__ = imp\n"
            "sys.argv = ['replication', 'list']\n"
            "runpy.run_module('replication', run_name='__main__', alter_sys=True)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=ENV, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 130 and proc.stderr.strip() == "interrupted", proc.stderr


# ----------------------------------------------------------------- 8. OS errors
def test_an_unwritable_out_is_one_line_naming_the_path(tmp_path, monkeypatch):
    out = tmp_path / "ro"

    def refuse(folder, what="run folder"):
        raise PermissionError(13, "Permission denied", str(Path(folder) / runfiles.LOCK))

    monkeypatch.setattr(rundir, "lock", refuse)
    code, err = main_cli("train", "main", "--episodes", 20, "--out", out, "--no-progress", *TINY_SET)
    assert code == 2 and one_line_error(err) and f"{out / runfiles.LOCK}: Permission denied" in err, err


def test_a_full_disk_at_a_checkpoint_keeps_the_run_resumable(tmp_path, monkeypatch):
    out = tmp_path / "run"
    real = rundir.save_checkpoint
    calls = {"n": 0}

    def full_disk(run_dir, learner, extra):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(28, "No space left on device", str(Path(run_dir) / runfiles.CKPT_TMP / "model.safetensors"))
        return real(run_dir, learner, extra)

    monkeypatch.setattr(rundir, "save_checkpoint", full_disk)
    settings = [a for k, v in {**TINY, "checkpoint_every": 10}.items() for a in ("--set", f"{k}={v}")]
    code, err = main_cli("train", "main", "--episodes", 40, "--out", out, "--no-progress", *settings)
    assert code == 2 and one_line_error(err) and "No space left on device" in err and "--resume" in err, err
    monkeypatch.setattr(rundir, "save_checkpoint", real)
    code, err = main_cli("train", "main", "--episodes", 40, "--out", out, "--no-progress", *settings, "--resume")
    assert code == 0, err
    assert verify(out) == 0


@pytest.mark.parametrize("where", ["replay rows", "model"])
def test_write_errors_that_name_no_file_are_reported_with_the_path(tmp_path, monkeypatch, where):
    """numpy reports a short write, safetensors a full disk, without the file's name."""
    import numpy as np
    from safetensors import SafetensorError

    out = tmp_path / "run"
    calls = {"n": 0}
    real_save, real_save_file = np.save, rundir.save_file

    def short_write(f, arr, **kw):
        calls["n"] += 1
        if calls["n"] == 5:  # the second checkpoint's first row file
            raise OSError("83200 requested and 51168 written")
        return real_save(f, arr, **kw)

    def full_disk(tensors, path, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise SafetensorError("Error while serializing: I/O error: No space left on device (os error 28)")
        return real_save_file(tensors, path, **kw)

    if where == "model":
        monkeypatch.setattr(rundir, "save_file", full_disk)
    else:
        monkeypatch.setattr(np, "save", short_write)
    settings = [a for k, v in {**TINY, "checkpoint_every": 10}.items() for a in ("--set", f"{k}={v}")]
    code, err = main_cli("train", "main", "--episodes", 40, "--out", out, "--no-progress", *settings)
    named = {"replay rows": f"{out / runfiles.REPLAY / 'rows-10-20.obs.npy'}: write failed",
             "model": f"{out / runfiles.CKPT_TMP / 'model.safetensors'}: No space left on device"}[where]
    assert code == 2 and one_line_error(err) and named in err and "--resume" in err, err
    assert not (out / runfiles.CKPT_TMP).exists()


# ----------------------------------------------------------------- 9. malformed files and arguments
def test_a_malformed_manifest_is_one_line(tested, tmp_path, capsys):
    run = copy(tested, tmp_path)
    manifest = json.loads((run / runfiles.MANIFEST).read_text())
    manifest["outputs"][runfiles.POLICY] = "0" * 64
    (run / runfiles.MANIFEST).write_text(json.dumps(manifest))
    code, err = main_cli("test", run, "--episodes", 2, "--out", tmp_path / "t")
    assert code == 2 and one_line_error(err) and "manifest.json" in err, err
    assert verify(run) == 1
    assert f"{run / runfiles.MANIFEST}: corrupt manifest" in capsys.readouterr().out


def test_a_checkpoint_meta_holding_zero_is_one_line(tmp_path):
    out = train_tiny(tmp_path / "run", episodes=40, stop_at=20)
    (out / runfiles.CKPT / "meta.json").write_text("0")
    code, err = main_cli("train", "main", "--episodes", 40, "--out", out, "--no-progress", *TINY_SET, "--resume")
    assert code == 2 and one_line_error(err) and "meta.json" in err, err


def test_a_bogus_scheduler_is_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = main_cli("replicate", "--scheduler", "bogus:x", "--data", tmp_path / "data", "--only", "main")
    assert code == 2 and one_line_error(err) and "--scheduler bogus:x" in err, err
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------- 10. resume after the test phase stopped
def test_resume_of_a_run_stopped_in_its_test_phase_says_how_to_test_it(finished, tmp_path):
    run = copy(finished, tmp_path)
    before = snapshot(run)
    code, err = main_cli("train", "main", "--episodes", 20, "--out", run, "--no-progress", *TINY_SET, "--resume")
    assert code == 2 and one_line_error(err) and f"python -m replication test {run}" in err, err
    assert "delete" not in err
    assert snapshot(run) == before


# ----------------------------------------------------------------- 11. file modes
def test_the_policy_file_has_the_mode_of_the_other_files(finished):
    modes = {p.name: p.stat().st_mode & 0o777 for p in finished.iterdir()}
    assert modes[runfiles.POLICY] == modes[runfiles.CONFIG] == modes[runfiles.MANIFEST], modes


def test_a_run_too_short_to_learn_says_so():
    from replication.cli import no_learning_note
    from replication.experiments import resolve

    note = no_learning_note(resolve("main", 0, 300))
    assert note and "25,600 transitions (1,024 episodes)" in note and "stay untrained" in note
    assert no_learning_note(resolve("main", 0, 2000)) is None


def test_replicate_checks_the_bytes_of_current_runs_before_figures_are_drawn(tmp_path, capsys):
    """A flipped byte in a published log: every run is current by its manifest, but replicate
    fails naming the file (so `make replicate` stops before `make figures`)."""
    from replication.replicate import replicate
    from replication.store import update_index

    data = tmp_path / "data"
    for run in ("pilot-main-s1000-20k", "pilot-control-s1000-20k"):
        shutil.copytree(REPO / "data" / run, data / run)
        update_index(data, run)
    assert replicate(plans=("pilot",), data_dir=data) == 0
    log = data / "pilot-main-s1000-20k" / runfiles.LOG
    raw = bytearray(log.read_bytes())
    raw[len(raw) // 2] ^= 0x01
    log.write_bytes(bytes(raw))
    capsys.readouterr()
    assert replicate(plans=("pilot",), data_dir=data) == 1
    out = capsys.readouterr().out
    assert "corrupt: " in out and f"{log}: sha256 does not match the manifest" in out


@pytest.mark.slow
def test_a_killed_replicate_leaves_no_orphans_and_the_next_one_resumes(tmp_path):
    """SIGKILL the scheduler while two trainings run: they stop with it (the kernel sends them
    SIGTERM, and they save a checkpoint), and a second replicate finishes the plan."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "replication", "replicate", "--quick", "--jobs", "2"]
    parent = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runs = tmp_path / "scratch" / "quick" / "runs"
    deadline = time.time() + 120
    children = []
    while time.time() < deadline and len(children) < 2:
        time.sleep(0.5)
        out = subprocess.run(["pgrep", "-P", str(parent.pid)], capture_output=True, text=True).stdout.split()
        children = [int(p) for p in out]
    assert len(children) == 2, "replicate did not start two trainings"
    time.sleep(3)
    parent.kill()
    parent.wait()
    deadline = time.time() + 60
    while time.time() < deadline and any(os.path.exists(f"/proc/{c}") and
                                         "Z" not in open(f"/proc/{c}/stat").read().split()[2] for c in children):
        time.sleep(0.5)
    alive = [c for c in children if os.path.exists(f"/proc/{c}") and "Z" not in open(f"/proc/{c}/stat").read().split()[2]]
    assert not alive, f"trainings {alive} outlived the killed replicate"
    assert runs.is_dir()
    again = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-2000:]
    assert "FAILED" not in again.stdout


def test_a_policy_refuses_an_environment_of_another_scene():
    import replication
    from replication.env import parallel_env

    policy = replication.load_policy(REPO / "data" / "main")  # trained with 3 deceivers
    obs, _ = parallel_env(n_deceivers=2).reset(seed=0)
    with pytest.raises(ValueError, match="does not fit the environment: observations of commander_0 .36 wide, trained on 40"):
        policy(obs)
    obs, _ = parallel_env().reset(seed=0)
    assert set(policy(obs)) == set(obs)


def test_the_published_data_verifies():
    """Every file of data/ against its manifest, every manifest against index.json, and
    certified.json against the manifests."""
    assert verify(REPO / "data") == 0


# ----------------------------------------------------------------- 16. a killed in-place test
def test_a_sigkilled_in_place_test_leaves_the_run_verifiable(finished, tmp_path, capsys):
    run = copy(finished, tmp_path)
    before = snapshot(run)
    proc = subprocess.Popen([sys.executable, "-m", "replication", "test", str(run), "--episodes", "1000000"],
                            cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while rundir.lock_holder(run) in (None, ""):
        assert proc.poll() is None and time.time() - t0 < 120
        time.sleep(0.05)
    capsys.readouterr()
    assert verify(run) == 1  # while a process writes it, the run is not verified
    assert "is writing this run" in capsys.readouterr().out
    proc.kill()
    proc.wait()
    assert snapshot(run) == {**before, runfiles.LOCK: (run / runfiles.LOCK).read_bytes()}
    assert verify(run) == 0
    assert "left by a command that was killed" in capsys.readouterr().out
    code, err = main_cli("test", run, "--episodes", 3)
    assert code == 0, err
    assert not (run / runfiles.LOCK).exists() and verify(run) == 0


# ----------------------------------------------------------------- verify: what a copy of one run can hide
def test_verify_of_one_published_run_checks_its_manifest_against_the_index(data_copy, capsys, monkeypatch):
    run = data_copy / PILOT.name
    assert verify(run) == 0
    manifest = json.loads((run / runfiles.MANIFEST).read_text())
    manifest["code_version"] = "0" * 64  # a field no other check reads
    (run / runfiles.MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    capsys.readouterr()
    assert verify(run) == 1
    assert "edited (its sha256 differs from" in capsys.readouterr().out
    monkeypatch.chdir(run)
    assert verify(Path(".")) == 1  # named from inside the run folder
    assert "edited (its sha256 differs from" in capsys.readouterr().out


def test_verify_refuses_symbolic_links_and_survives_a_loop(data_copy, tmp_path, capsys):
    run = data_copy / PILOT.name
    policy = run / runfiles.POLICY
    elsewhere = tmp_path / "policy.safetensors"
    shutil.move(policy, elsewhere)
    policy.symlink_to(elsewhere)  # the same bytes, but not the run's own file
    capsys.readouterr()
    assert verify(data_copy) == 1 and verify(run) == 1
    assert f"MISMATCH {policy}: a symbolic link" in capsys.readouterr().out
    policy.unlink()
    shutil.move(elsewhere, policy)
    loop = data_copy / "loop"
    loop.symlink_to(loop)
    (run / "loop").symlink_to(run / "loop")
    assert verify(data_copy) == 1
    out = capsys.readouterr().out
    assert f"MISMATCH {loop}: a symbolic link" in out and f"MISMATCH {run / 'loop'}: not listed" in out


@pytest.mark.parametrize("what", ["a fingerprint", "a code version's date", "the reference commit"])
def test_verify_sees_one_hex_digit_changed_anywhere_in_certified_json(data_copy, capsys, what):
    cert_path = data_copy / "certified.json"
    cert = json.loads(cert_path.read_text())
    platform = next(iter(cert["platforms"].values()))
    family = next(iter(platform["fingerprints"]))
    entry = next(iter(cert["code_versions"].values()))
    swap = lambda h: ("1" if h[0] == "0" else "0") + h[1:]  # noqa: E731  still a valid digest
    if what == "a fingerprint":
        platform["fingerprints"][family] = swap(platform["fingerprints"][family])
    elif what == "a code version's date":
        entry["date"] = entry["date"][:-1] + ("1" if entry["date"][-1] != "1" else "2")
    else:
        cert["reference_commit"] = swap(cert["reference_commit"])
    cert_path.write_text(json.dumps(cert, indent=2, sort_keys=True) + "\n")
    capsys.readouterr()
    assert verify(data_copy) == 1
    assert f"MISMATCH {cert_path}: corrupt or edited" in capsys.readouterr().out


@pytest.mark.parametrize("kind", ["folder", "symbolic link"])
def test_a_lock_that_is_not_a_plain_file_is_reported(tested, tmp_path, kind, capsys):
    run = copy(tested, tmp_path)
    if kind == "folder":
        (run / runfiles.LOCK).mkdir()
    else:
        (run / runfiles.LOCK).symlink_to(tmp_path / "elsewhere")
    capsys.readouterr()
    assert rundir.lock_holder(run) is None and verify(run) == 1
    assert f"MISMATCH {run / runfiles.LOCK}: not listed in the manifest" in capsys.readouterr().out


# ----------------------------------------------------------------- round 3: writes into data/, resuming before the test
def test_train_refuses_an_out_that_a_link_puts_in_a_data_folder(data_copy, tmp_path):
    """CL09: `train --out LINK/new`, LINK a symbolic link to a data folder."""
    link = tmp_path / "link"
    link.symlink_to(data_copy)
    code, err = main_cli("train", "main", "--episodes", 20, "--out", link / "new", "--no-progress", *TINY_SET)
    assert code == 2 and one_line_error(err) and f"lies in the data folder {data_copy}" in err, err
    assert not (data_copy / "new").exists()


def test_reproduce_refuses_an_out_in_a_data_folder(data_copy):
    """CL10: a rerun is scratch; it never lands in data/."""
    code, err = main_cli("reproduce", data_copy / PILOT.name, "--quick", "--out", data_copy / "X", "--data", data_copy)
    assert code == 2 and one_line_error(err) and "lies in the data folder" in err, err
    assert not (data_copy / "X").exists()


def test_the_same_command_resumes_a_run_stopped_before_its_test_episodes(tmp_path):
    """Killed after training, before the test phase: the same command with --resume plays the test
    episodes and finishes the run."""
    out = tmp_path / "run"
    args = ["train", "main", "--episodes", 20, "--out", out, "--no-progress", *TINY_SET]
    code, _ = main_cli(*args, "--test-episodes", 0)  # the state a kill between the two phases leaves
    assert code == 0 and rundir.is_finished(out) and not rundir.is_tested(out)
    code, err = main_cli(*args, "--test-episodes", 20, "--resume")
    assert code == 0, err
    assert "playing its 20 test episodes" in err and rundir.is_tested(out)
    assert json.loads((out / runfiles.TEST_STATS).read_text())["episodes"] == 20


def test_a_stray_file_in_a_stopped_run_is_not_sealed_into_its_manifest(tmp_path):
    """K19: the finish refuses it by name; once it is gone, the same command resumes and finishes."""
    out = train_tiny(tmp_path / "run", episodes=40, stop_at=20)
    (out / "notes.txt").write_text("not an output")
    args = ["train", "main", "--episodes", 40, "--out", out, "--no-progress", *TINY_SET, "--test-episodes", 0, "--resume"]
    code, err = main_cli(*args)
    assert code == 2 and one_line_error(err) and "notes.txt, which no run writes" in err, err
    assert not rundir.is_finished(out)
    (out / "notes.txt").unlink()
    code, err = main_cli(*args)
    assert code == 0, err
    assert "notes.txt" not in json.loads((out / runfiles.MANIFEST).read_text())["outputs"]


@pytest.mark.parametrize("when", ["last batch", "finish"])
def test_a_stop_in_the_last_batch_or_the_finish_is_honoured(tmp_path, monkeypatch, when):
    """S10, S10b: a stop request at any moment before the test phase ends exits 130 and leaves the
    run resumable; the same command with --resume then plays the test episodes."""
    import signal

    from replication.learner import Learner
    from replication.train import Trainer

    if when == "last batch":
        real = Learner.run_batch

        def run_batch(self):
            stats = real(self)
            if self.done:
                signal.raise_signal(signal.SIGINT)
            return stats
        monkeypatch.setattr(Learner, "run_batch", run_batch)
    else:
        real = Trainer.finish

        def finish(self):
            signal.raise_signal(signal.SIGINT)
            real(self)
        monkeypatch.setattr(Trainer, "finish", finish)
    out = tmp_path / "run"
    args = ["train", "main", "--episodes", 20, "--out", out, "--no-progress", *TINY_SET, "--test-episodes", 20]
    code, err = main_cli(*args)
    assert code == 130, err
    assert "stopped after the training finished" in err and not rundir.is_tested(out)
    monkeypatch.undo()
    code, err = main_cli(*args, "--resume")
    assert code == 0, err
    assert rundir.is_tested(out)


def test_test_out_keeps_a_lock_file_that_was_there(tmp_path):
    """CK03: `test RUN --out P` plays into P and leaves P's own .lock as it found it."""
    out = tmp_path / "P"
    out.mkdir()
    (out / runfiles.LOCK).write_text("someone else's\n")
    code, err = main_cli("test", PILOT, "--episodes", 20, "--out", out)
    assert code == 0, err
    assert (out / runfiles.LOCK).read_text() == "someone else's\n" and (out / runfiles.TEST_STATS).exists()


def test_list_names_an_unknown_family():
    """CL12: not a silent exit 0."""
    code, err = main_cli("list", "--family", "nosuch")
    assert code == 2 and one_line_error(err) and "unknown family 'nosuch'; known: ensemble" in err


def test_a_buffer_past_the_memory_limit_fails_in_one_line(tmp_path):
    """RF07: a replay buffer of 10 million rows under a 6 GB address-space limit."""
    import resource
    import subprocess
    import sys

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (6_000_000_000, 6_000_000_000))

    proc = subprocess.run([sys.executable, "-m", "replication", "train", "main", "--episodes", "200", "--out",
                           str(tmp_path / "big"), "--no-progress", "--set", "buffer_size=10000000", "--test-episodes", "0"],
                          capture_output=True, text=True, preexec_fn=limit, timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "not enough memory for `train`" in proc.stderr


def test_add_test_outputs_does_not_call_a_corrupt_file_present(data_copy):
    """TT02."""
    traj = data_copy / PILOT.name / runfiles.TRAJECTORIES
    traj.write_text(traj.read_text().replace("positions", "Positions", 1))
    code, err = main_cli("add-test-outputs", data_copy / PILOT.name)
    assert code == 2 and f"error: {traj}: sha256 does not match the manifest" in err, err


@pytest.mark.slow
def test_rendering_past_the_memory_limit_fails_in_one_line(tested, tmp_path):
    """CL15: render --episodes 1000000000 under a 6 GB address-space limit."""
    import resource
    import subprocess
    import sys

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (6_000_000_000, 6_000_000_000))

    proc = subprocess.run([sys.executable, "-m", "replication", "render", str(tested), "--episodes", "1000000000",
                           "--out", str(tmp_path / "anim")], capture_output=True, text=True, preexec_fn=limit, timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "not enough memory for `render`" in proc.stderr
    assert not (tmp_path / "anim").exists() or not any((tmp_path / "anim").iterdir())
