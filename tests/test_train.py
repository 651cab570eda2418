"""Training runs: determinism across processes, exact resume after SIGKILL or SIGTERM, clear errors."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from replication import rundir
from replication.experiments import EXPERIMENTS, resolve
from replication.learner import THREADS
from replication.numerics import describe, platform_id
from replication.runfiles import CKPT, CKPT_TMP, CONFIG, LOG, MANIFEST, POLICY, PROGRESS, REPLAY, TEST_LOG, TEST_STATS
from replication.train import prepare_run_dir

# A small run that learns: updates start after 20 episodes, small batch and buffer.
SMALL = ["--set", "n_worlds=10", "--set", "learning_starts=500", "--set", "batch_size=64",
         "--set", "buffer_size=2000", "--set", "checkpoint_every=30", "--set", "update_every=50"]
SMALL_SET = dict(a.split("=") for a in SMALL[1::2])
REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def cli(*args, check=True, **kw):
    proc = subprocess.run([sys.executable, "-m", "replication", *args], cwd=REPO, env=ENV,
                          capture_output=True, text=True, timeout=300, **kw)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stderr[-3000:]}")
    return proc


def train(out, *extra, episodes=120, seed=0, experiment="main"):
    return cli("train", experiment, "--seed", str(seed), "--episodes", str(episodes), "--out", str(out),
               "--no-progress", *SMALL, *extra)


def outputs(run):
    return (run / LOG).read_bytes(), (run / POLICY).read_bytes()


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    train(out)
    return out


@pytest.mark.slow
def test_same_seed_two_processes_identical_and_other_seed_differs(reference_run, tmp_path):
    train(tmp_path / "again")
    assert outputs(tmp_path / "again") == outputs(reference_run)
    train(tmp_path / "seed1", seed=1)
    log0, pol0 = outputs(reference_run)
    log1, pol1 = outputs(tmp_path / "seed1")
    assert log1 != log0 and pol1 != pol0


def test_log_has_one_row_per_episode_with_all_columns(reference_run):
    log = pd.read_csv(reference_run / LOG)
    assert list(log["episode"]) == list(range(120))
    for col in ["T", "Ta", "Tr", "return/commander_0", "return/deceiver_2", "term/attacker/target_reached",
                "term/deceiver/gauss_quadratic", "term/guardian/contact", "contacts/attacker_1", "lured", "deceiver_distance"]:
        assert col in log.columns, col
    assert "term/deceiver/evade_distance" not in log.columns  # not part of the deception reward
    assert (log["Ta"] <= log["T"]).all()
    manifest = json.loads((reference_run / MANIFEST).read_text())
    for key in ("command", "config", "seed", "git", "environment", "threads", "train_wall_seconds", "outputs", "code_version"):
        assert key in manifest, key
    assert set(manifest["outputs"]) == {CONFIG, LOG, POLICY}
    assert manifest["config"]["maddpg"]["batch_size"] == 64


def wait_for(pred, timeout=120):
    t0 = time.time()
    while not pred():
        if time.time() - t0 > timeout:
            raise TimeoutError
        time.sleep(0.01)


def test_sigkill_then_resume_equals_uninterrupted(reference_run, tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "replication", "train", "main", "--episodes", "120", "--out", str(out), "--no-progress", *SMALL]
    proc = subprocess.Popen(cmd, cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # kill once the second checkpoint exists and the run is past it
    wait_for(lambda: (out / PROGRESS).exists() and json.loads((out / PROGRESS).read_text() or "{}").get("episode", 0) >= 70)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / LOG).exists(), "a killed run must not look finished"
    train(out, "--resume")
    assert outputs(out) == outputs(reference_run)


def test_crash_during_checkpoint_write_then_resume_equals_uninterrupted(reference_run, tmp_path, monkeypatch):
    """A crash halfway through writing a checkpoint leaves the previous one usable."""
    cfg = resolve("main", 0, 120, SMALL_SET)
    out = tmp_path / "crash"
    trainer = prepare_run_dir(cfg, out, resume=False)
    real_save = np.save
    calls = {"n": 0}

    def dying_save(path, arr, **kw):
        if trainer.episode >= 60:  # the second checkpoint: die after its first buffer file
            calls["n"] += 1
            if calls["n"] == 2:
                raise SystemExit("simulated crash")
        return real_save(path, arr, **kw)

    monkeypatch.setattr(np, "save", dying_save)
    with pytest.raises(SystemExit):
        trainer.train(progress=False)
    monkeypatch.setattr(np, "save", real_save)
    assert (out / CKPT_TMP).exists() and (out / CKPT / "meta.json").exists()
    assert (out / REPLAY / "rows-30-60.obs.npy").exists()  # the half-written second checkpoint's rows
    resumed = prepare_run_dir(cfg, out, resume=True)
    assert resumed.episode == 30
    resumed.train(progress=False)
    assert outputs(out) == outputs(reference_run)


@pytest.mark.slow
def test_sigterm_saves_and_exits_cleanly_then_resumes(reference_run, tmp_path):
    out = tmp_path / "term"
    cmd = [sys.executable, "-m", "replication", "train", "main", "--episodes", "120", "--out", str(out), "--no-progress", *SMALL]
    proc = subprocess.Popen(cmd, cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: (out / PROGRESS).exists())  # after the first of 12 batches: the run cannot finish first
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "stopping: saving checkpoint of main seed 0" in err
    assert "checkpoint saved" in err and "--resume" in err
    assert (out / CKPT / "meta.json").exists()
    train(out, "--resume")
    assert outputs(out) == outputs(reference_run)


# ----------------------------------------------------------------------------- bad input
def main_cli(*args):
    """The command line in this process: (exit status, stderr)."""
    import contextlib
    import io

    from replication.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, err.getvalue()


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "mian"], "unknown experiment 'mian'"),
        (["train", "main", "--set", "lrr=0.1"], "unknown --set key 'lrr'"),
        (["train", "main", "--set", "batch_size=big"], "--set batch_size=big: expected a int"),
        (["train", "main", "--set", "n_deceivers=7"], "n_deceivers must be in [0, max_deceivers=4]"),
        (["train", "main", "--set", "lr"], "--set expects key=value"),
        (["train", "main", "--episodes", "0"], "--episodes must be >= 1"),
        (["train", "main", "--set", "lr=nan"], "lr must be a finite number"),
        (["train", "main", "--seed", "-1"], "--seed must be a non-negative integer"),
        (["train", "main", "--set", "buffer_size=100"], "buffer_size (100) must be at least batch_size"),
        (["train", "main", "--set", "buffer_size=2000", "--set", "batch_size=64"], "and learning_starts (25600)"),
        (["train", "main", "--set", "gamma=1.5"], "gamma must be in (0, 1]"),
        (["train", "main", "--set", "tau=2"], "tau must be in (0, 1]"),
        (["train", "main", "--test-episodes", "-5"], "--test-episodes must be >= 0"),
        (["test", "/nonexistent/run"], "no such run folder"),
        (["replicate", "--jobs", "0"], "--jobs must be at least 1"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message_and_writes_nothing(args, message, tmp_path):
    code, err = main_cli(*args, "--out", tmp_path / "x") if args[0] == "train" else main_cli(*args)
    assert code == 2, err
    assert message in err and err.count("\n") == 1, err  # one line
    assert not (tmp_path / "x").exists()


def test_bad_input_from_the_shell_exits_2():
    proc = cli("train", "mian", check=False)
    assert proc.returncode == 2 and proc.stderr.strip() == "error: unknown experiment 'mian'; see `python -m replication list`"


def test_finished_run_folder_is_never_overwritten(reference_run):
    before = outputs(reference_run)
    code, err = main_cli("train", "main", "--episodes", "120", "--out", reference_run, "--no-progress", *SMALL)
    assert code == 2 and "holds a finished run" in err
    assert outputs(reference_run) == before


def stopped_run(tmp_path, name="stopped", stop_at=30):
    """A run folder stopped at episode ``stop_at`` (in-process, through the stop flag)."""
    cfg = resolve("main", 0, 120, SMALL_SET)
    out = tmp_path / name
    trainer = prepare_run_dir(cfg, out, resume=False)
    real = trainer.learner.run_batch

    def batch_then_stop():
        stats = real()
        if trainer.episode >= stop_at:
            trainer.stop_requested = True
        return stats

    trainer.learner.run_batch = batch_then_stop
    from replication.train import Interrupted

    with pytest.raises(Interrupted):
        trainer.train(progress=False)
    return out


def test_checkpoints_write_only_new_rows_and_resume_after_the_ring_wraps(reference_run, tmp_path):
    """The buffer holds 80 episodes; checkpoints every 30 write only the rows filled since the last
    one. Stopped at episode 110 (the ring has wrapped), the run resumes to the same bytes."""
    out = stopped_run(tmp_path, stop_at=110)
    meta = json.loads((out / CKPT / "meta.json").read_text())
    # checkpoints at 30, 60, 90 and the stop; rows-0-30 is fully overwritten by episodes 80-109
    assert [c["name"] for c in meta["replay"]] == ["rows-30-60", "rows-60-80", "rows-80-90", "rows-90-110"]
    assert sorted(p.name for p in (out / REPLAY).iterdir()) == sorted(
        f"{c['name']}.{a}.npy" for c in meta["replay"] for a in ("obs", "act", "rew", "done"))
    assert meta["episode"] == 110
    resumed = prepare_run_dir(resolve("main", 0, 120, SMALL_SET), out, resume=True)
    assert resumed.episode == 110
    resumed.lock.release()
    train(out, "--resume")
    assert outputs(out) == outputs(reference_run)
    assert not (out / REPLAY).exists()  # a finished run keeps no checkpoint


def test_a_checkpoint_of_format_1_still_resumes_to_the_same_bytes(reference_run, tmp_path):
    """Format 1 kept the whole buffer inside checkpoint/ (buffer.<array>.npy); runs stopped then
    resume with this code."""
    from replication.provenance import sha256_file

    out = stopped_run(tmp_path, stop_at=60)
    ckpt, meta = out / CKPT, json.loads((out / CKPT / "meta.json").read_text())
    h = meta["buffer_counters"][6]
    for a in ("obs", "act", "rew", "done"):
        full = None
        for c in meta["replay"]:
            rows = np.load(out / REPLAY / f"{c['name']}.{a}.npy")
            if full is None:
                full = np.zeros((h, *rows.shape[1:]), rows.dtype)
            full[c["row"]:c["row"] + len(rows)] = rows
        np.save(ckpt / f"buffer.{a}.npy", full)
    np.save(ckpt / "buffer.counters.npy", np.asarray(meta["buffer_counters"], dtype=np.int64))
    shutil.rmtree(out / REPLAY)
    files = {p.name: sha256_file(p) for p in ckpt.iterdir() if p.name != "meta.json"}
    for key in ("replay", "buffer_counters"):
        del meta[key]
    (ckpt / "meta.json").write_text(json.dumps({**meta, "format": 1, "files": files}))
    train(out, "--resume")
    assert outputs(out) == outputs(reference_run)


def test_resume_refuses_another_configuration(tmp_path):
    out = stopped_run(tmp_path)
    code, err = main_cli("train", "main", "--episodes", "120", "--out", out, "--no-progress", *SMALL, "--set", "lr=0.001", "--resume")
    assert code == 2 and "another configuration" in err
    code, err = main_cli("train", "control", "--episodes", "120", "--out", out, "--no-progress", *SMALL, "--resume")
    assert code == 2 and "another configuration" in err
    code, err = main_cli("train", "main", "--episodes", "120", "--out", out, "--no-progress", *SMALL)
    assert code == 2 and "add --resume" in err


@pytest.mark.parametrize("damage", ["truncate", "flip", "meta"])
def test_corrupt_checkpoint_is_refused_and_left_in_place(tmp_path, damage):
    out = stopped_run(tmp_path)
    ckpt = out / CKPT
    replay = sorted((out / REPLAY).glob("*.obs.npy"))[0]
    target = {"truncate": ckpt / "model.safetensors", "flip": replay, "meta": ckpt / "meta.json"}[damage]
    data = bytearray(target.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 2]
    elif damage == "flip":
        data[-5] ^= 0xFF
    else:
        data = data[:10]
    target.write_bytes(bytes(data))
    snapshot = {p.name: p.read_bytes() for folder in (ckpt, out / REPLAY) for p in folder.iterdir()}
    code, err = main_cli("train", "main", "--episodes", "120", "--out", out, "--no-progress", *SMALL, "--resume")
    assert code == 2 and "corrupt" in err, err
    assert {p.name: p.read_bytes() for folder in (ckpt, out / REPLAY) for p in folder.iterdir()} == snapshot


def test_checkpoint_of_another_code_version_is_refused(tmp_path):
    out = stopped_run(tmp_path)
    meta = json.loads((out / CKPT / "meta.json").read_text())
    meta["code_version"] = "0" * 64
    (out / CKPT / "meta.json").write_text(json.dumps(meta))
    code, err = main_cli("train", "main", "--episodes", "120", "--out", out, "--no-progress", *SMALL, "--resume")
    assert code == 2 and "another code version" in err


def test_checkpoint_of_another_numeric_platform_is_refused(tmp_path, monkeypatch):
    out = stopped_run(tmp_path)
    meta = json.loads((out / CKPT / "meta.json").read_text())
    assert meta["numeric_platform"] == platform_id(describe(THREADS))
    snapshot = {p.name: p.read_bytes() for p in (out / CKPT).iterdir()}
    monkeypatch.setattr(rundir, "platform_id", lambda desc: "x86_64-other-avx2-mkl_2024.2-torch2.13.0-numpy2.4.6-t1")
    code, err = main_cli("train", "main", "--episodes", "120", "--out", out, "--no-progress", *SMALL, "--resume")
    assert code == 2 and "written on numeric platform" in err and "x86_64-other-avx2" in err, err
    assert {p.name: p.read_bytes() for p in (out / CKPT).iterdir()} == snapshot  # the checkpoint is kept


# ----------------------------------------------------------------------------- registry
SMOKE = [e for e in EXPERIMENTS if EXPERIMENTS[e].family == "paper"] + ["screen-p20-nd3", "screen-p19-nd0", "ablate-p05-none"]


def test_every_registered_experiment_resolves():
    for name in EXPERIMENTS:
        assert resolve(name).experiment == name


@pytest.mark.parametrize("name", SMOKE)
def test_registered_experiments_smoke_run(name, tmp_path):
    cfg = resolve(name, 0, 20, {"n_worlds": 10, "learning_starts": 250, "batch_size": 32, "buffer_size": 1000, "update_every": 50})
    exp = EXPERIMENTS[name]
    assert cfg.episodes == 20 and resolve(name).episodes == exp.episodes
    if name.startswith("sweep-nd"):
        assert cfg.scenario.n_deceivers == int(name[-1])
    assert (cfg.scenario.deceiver_reward == "evade") == (name == "control")
    trainer = prepare_run_dir(cfg, tmp_path / name, resume=False)
    trainer.train(progress=False)
    log = pd.read_csv(tmp_path / name / LOG)
    assert len(log) == 20 and trainer.learner.updates > 0


def test_set_names_of_the_three_configs_do_not_overlap():
    import dataclasses

    from replication.env.config import ScenarioConfig
    from replication.maddpg import MADDPGConfig
    from replication.runconfig import RunSettings, field_owners

    names = [f.name for cls in (ScenarioConfig, MADDPGConfig, RunSettings) for f in dataclasses.fields(cls)]
    assert len(names) == len(set(names)) == len(field_owners())


def test_every_config_validates_itself_from_any_entry_point():
    from replication.env.config import ConfigError
    from replication.runconfig import RunConfig, RunSettings

    good = resolve("main").to_dict()
    with pytest.raises(ConfigError, match="gamma"):
        RunConfig.from_dict({**good, "maddpg": {**good["maddpg"], "gamma": 1.5}})
    with pytest.raises(ConfigError, match="not a run configuration"):
        RunConfig.from_dict({"experiment": "main"})
    with pytest.raises(ConfigError, match="n_worlds"):
        RunSettings(n_worlds=0)
    with pytest.raises(ConfigError, match="--seed"):
        RunConfig.from_dict({**good, "seed": -3})


def test_sweep_nd3_is_the_main_run():
    assert resolve("sweep-nd3").scenario == resolve("main").scenario
    assert EXPERIMENTS["sweep-nd3"].same_as == "main"


def test_updates_follow_openai_ratio(tmp_path):
    """One update round per update_every transitions once learning_starts transitions are stored."""
    cfg = resolve("main", 0, 100, {"n_worlds": 20, "learning_starts": 1000, "update_every": 100, "batch_size": 32, "buffer_size": 5000})
    trainer = prepare_run_dir(cfg, tmp_path / "r", resume=False)
    trainer.train(progress=False)
    # 2,500 transitions; from the step at which 1,000 are stored, one round per 100: rounds at 1,000..2,500
    assert trainer.learner.transitions == 2500 and trainer.learner.updates == 16


# ----------------------------------------------------------------------------- after training
def test_test_command_writes_table2_statistics(reference_run, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(reference_run, run)
    proc = cli("test", str(run), "--episodes", "30")  # through the shell once
    assert "test over 30 episodes" in proc.stdout
    stats = json.loads((run / TEST_STATS).read_text())
    log = pd.read_csv(run / TEST_LOG)
    assert stats["episodes"] == 30 == len(log)
    assert stats["T"] == log["T"].sum() and stats["Tr"] == log["Tr"].sum()
    manifest = json.loads((run / MANIFEST).read_text())
    assert {TEST_STATS, TEST_LOG} <= set(manifest["outputs"])
    again = tmp_path / "again"
    shutil.copytree(reference_run, again)
    assert main_cli("test", again, "--episodes", "30")[0] == 0
    assert (again / TEST_LOG).read_bytes() == (run / TEST_LOG).read_bytes()


def test_render_writes_gif_and_mp4(reference_run, tmp_path):
    from replication.evaluate import render_run

    paths = render_run(reference_run, tmp_path)
    assert {p.suffix for p in paths} == {".gif", ".mp4"} and all(p.stat().st_size > 1000 for p in paths)
    import imageio.v3 as iio

    frames = iio.imread(next(p for p in paths if p.suffix == ".gif"))
    assert frames.shape == (26, 600, 600, 3)  # start state + 25 steps


def test_load_policy_plays_a_pettingzoo_episode(reference_run):
    import replication
    from replication.env import parallel_env

    policy = replication.load_policy(reference_run)
    env = parallel_env(**{k: v for k, v in policy.scenario.items()})

    def episode():
        obs, _ = env.reset(seed=0)
        assert policy(obs)["attacker_0"].dtype == np.float32
        np.testing.assert_allclose(policy(obs)["attacker_0"].sum(), 1.0, rtol=1e-5)
        total, steps = {a: 0.0 for a in env.agents}, 0
        while env.agents:
            actions = policy(obs)
            assert all(env.action_space(a).contains(actions[a]) for a in actions)
            obs, rew, _, _, _ = env.step(actions)
            steps += 1
            for a, r in rew.items():
                total[a] += r
        return total, steps

    first, steps = episode()
    assert steps == 25 and len(first) == 8
    assert episode() == (first, steps)  # noise-free: the same start state replays the same episode


def _package_copy(tmp_path):
    import shutil

    import replication.provenance as prov

    src = tmp_path / "replication"
    shutil.copytree(prov.PACKAGE_DIR, src, ignore=shutil.ignore_patterns("__pycache__"))
    return prov, src


def test_code_version_ignores_documentation_but_not_code(tmp_path):
    prov, src = _package_copy(tmp_path)
    base = prov.code_version(src)
    learner = src / "learner.py"
    text = learner.read_text()
    learner.write_text(text.replace('"""The training step:', '"""The training step (edited docs):', 1) + "\n# a comment\n")
    assert prov.code_version(src) == base
    learner.write_text(text.replace("THREADS = 1", "THREADS = 2"))
    assert prov.code_version(src) != base


def test_code_version_ignores_messages_progress_bars_and_the_cli(tmp_path):
    """I/O lives outside the result modules: editing an error message of the run folder, the
    progress bar's unit or the CLI leaves every published run current."""
    prov, src = _package_copy(tmp_path)
    base = prov.code_version(src)
    for rel, old, new in (("rundir.py", "holds no finished run", "has no finished run in it"),
                          ("train.py", 'unit="ep"', 'unit="episode"'),
                          ("cli.py", "train one experiment", "train an experiment")):
        path = src / rel
        assert old in path.read_text(), (rel, old)
        path.write_text(path.read_text().replace(old, new))
    assert prov.code_version(src) == base


def test_result_modules_follow_the_import_graph(tmp_path):
    prov, src = _package_copy(tmp_path)
    mods = set(prov.result_modules(src))
    assert {"actions.py", "learner.py", "rollout.py", "maddpg.py", "buffer.py", "env/world.py", "env/rewards.py", "env/config.py",
            "metrics.py", "seeding.py", "runconfig.py", "policy.py"} == mods
    # a new module imported by the training step is covered at once
    (src / "schedule.py").write_text("RATE = 1\n")
    learner = src / "learner.py"
    learner.write_text(learner.read_text().replace("from replication.buffer import", "from replication import schedule\nfrom replication.buffer import", 1))  # noqa: E501
    assert "schedule.py" in prov.result_modules(src)
    base = prov.code_version(src)
    (src / "schedule.py").write_text("RATE = 2\n")
    assert prov.code_version(src) != base
