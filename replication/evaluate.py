"""Test episodes of a finished run (the paper's Table 2 protocol) and rendered episodes.

``test`` plays the final policies without learning or exploration noise for a number of episodes
(1,000 in the paper) from start states drawn from the run's own test stream, and writes
``test_episodes.csv.gz`` (the per-episode log, same columns as training) and ``test_stats.json``
(T, Ta, Ta/T, Tr summed over the test episodes, plus mean returns per role). A run whose test
episodes are already recorded is sealed: testing it again writes into another folder (``out``).
With them it writes ``test_reach.csv.gz`` (per test episode: Tr and the first step at which an
attacker touches a target; replication.metrics.decompose_tr) and ``test_trajectories.json`` (the
positions of the first ``RENDER_EPISODES`` episodes of the rendering stream, from which the episode
figures and animations are drawn, so that results/ never re-simulates a policy).
``add_test_outputs`` adds those two files to a published run that predates them: it replays the
run's test episodes and writes them only if the replay equals the recorded test log byte for byte.
``render`` writes a GIF and an MP4 of test episodes, never into the run folder.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from replication import rundir, runfiles
from replication.env.render import render_frame, save_animation
from replication.experiments import reproduce_line
from replication.provenance import atomic_write_bytes, atomic_write_json, code_version, sha256_file
from replication.rollout import TestOutputs, play, test_outputs
from replication.rundir import RunError, open_run

RENDER_DIR = Path("scratch/render")


def test_run(run_dir: Path, episodes: int = 1000, out: Path | None = None) -> dict:
    """Play ``episodes`` test episodes of a finished run. Into the run folder (recorded in its
    manifest) unless the folder is sealed or ``out`` is given: then into ``out`` only, which may
    not be or lie in a run or data folder (rundir.foreign_folder). Whether the run is sealed is
    checked under its lock, so of two `test` commands on one run only the first plays."""
    run_dir = Path(run_dir)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise RunError(f"--episodes must be >= 1, got {episodes}")
    dest = Path(out) if out is not None else run_dir
    in_place = dest.resolve() == run_dir.resolve()
    if dest.exists() and not dest.is_dir():
        raise RunError(f"--out {dest} is a file, not a folder")
    if not in_place and (why := rundir.foreign_folder(dest)):
        raise RunError(f"--out {why}; give a folder outside every run and data folder")
    if in_place and (data := rundir.data_folder_of(run_dir)) is not None:
        raise RunError(f"{run_dir} is in the data folder {data} (published runs are read-only); "
                       "give --out FOLDER (another folder) to play its test episodes elsewhere")
    cfg, policy = open_run(run_dir)
    with rundir.lock(dest, "folder") as held:
        if in_place and rundir.is_tested(run_dir):  # under the lock: one of two `test` commands on a run plays them
            raise RunError(f"{run_dir} already holds its test episodes (a published run is read-only); "
                           "give --out FOLDER (another folder) to play them elsewhere")
        out = test_outputs(cfg, policy, episodes)
        atomic_write_bytes(dest / runfiles.TEST_LOG, out.log)
        atomic_write_bytes(dest / runfiles.TEST_STATS, out.stats)
        _write_extras(dest, out)
        if in_place:
            rundir.write_manifest(run_dir, cfg, {"test": {"episodes": episodes,
                                                     "command": f"python -m replication test {run_dir} --episodes {episodes}"}},
                             reproduce=reproduce_line(cfg))
        if not in_place:  # a folder given by --out is someone else's: a .lock found there stays as it was (CK03)
            held.release()
    return out.summary


def _write_extras(dest: Path, out: TestOutputs) -> None:
    atomic_write_bytes(dest / runfiles.TEST_REACH, out.reach)
    atomic_write_bytes(dest / runfiles.TRAJECTORIES, out.trajectories)


def add_test_outputs(run_dir: Path) -> str:
    """Add test_reach.csv.gz and test_trajectories.json to a published, tested run that lacks them.

    The run's test episodes are played again with its final policy; the files are written only if
    the replayed test log equals test_episodes.csv.gz byte for byte (the same code and numeric
    platform as the run's), and the manifest then lists them, with how they were made. Returns
    "added" or "present"; RunError if the replay differs (nothing is written)."""

    run_dir = Path(run_dir)
    if not rundir.is_tested(run_dir):
        raise RunError(f"{run_dir}: holds no tested run")
    if all((run_dir / f).exists() for f in runfiles.TEST_EXTRAS):
        bad = [p for p in rundir.manifest_problems(run_dir) if any(p.startswith(f"{run_dir / f}:") for f in runfiles.TEST_EXTRAS)]
        if bad:  # TT02: present but not the run's
            raise RunError(f"{bad[0]}; restore it (e.g. from git), or remove it to have it made again")
        return "present"
    cfg, policy = open_run(run_dir)
    with rundir.lock(run_dir):
        manifest = rundir.read_json(run_dir / runfiles.MANIFEST, "manifest")
        episodes = manifest["test"]["episodes"]
        out = test_outputs(cfg, policy, episodes)
        if out.log != (run_dir / runfiles.TEST_LOG).read_bytes():
            raise RunError(f"{run_dir}: the replayed test episodes differ from {runfiles.TEST_LOG}; its test-phase outputs "
                           "can be added only with code and a numeric platform that reproduce the run")
        _write_extras(run_dir, out)
        for name in runfiles.TEST_EXTRAS:
            manifest["outputs"][name] = {"sha256": sha256_file(run_dir / name), "bytes": (run_dir / name).stat().st_size}
        manifest["outputs"] = dict(sorted(manifest["outputs"].items()))
        manifest["test_outputs_added"] = {
            "files": list(runfiles.TEST_EXTRAS), "code_version": code_version(),
            "command": f"python -m replication add-test-outputs {run_dir}",
            "check": f"the replayed {episodes} test episodes equal {runfiles.TEST_LOG} byte for byte"}
        atomic_write_json(run_dir / runfiles.MANIFEST, manifest)
    return "added"


def record_episodes(run_dir: Path, worlds: int = 1, episode_seed: int = 0):
    """Play ``worlds`` test episodes of a finished run from the start states numbered
    ``episode_seed``, ...; returns (config, per-episode log, frames per episode)."""
    for name, value, low in (("--episodes", worlds, 1), ("--first", episode_seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise RunError(f"{name} must be >= {low}, got {value}")
    cfg, policy = open_run(run_dir)
    frames = [[] for _ in range(worlds)]

    def record(env):
        for w in range(worlds):
            frames[w].append(render_frame(env, w))

    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 7, episode_seed]))
    log = play(cfg, policy, worlds, rng, n_worlds=worlds, on_step=record)
    return cfg, log, frames


def render_run(run_dir: Path, out: Path | None = None, worlds: int = 1, episode_seed: int = 0) -> list[Path]:
    """GIF and MP4 of test episodes (0.1 s per step) of a finished run, into ``out`` (default
    scratch/render/<run folder name>)."""
    run_dir = Path(run_dir)
    out = Path(out) if out else RENDER_DIR / run_dir.resolve().name
    if out.exists() and not out.is_dir():
        raise RunError(f"--out {out} is a file, not a folder")
    if out.resolve() == run_dir.resolve():
        raise RunError(f"--out {out} is the run folder; animations go elsewhere")
    if why := rundir.foreign_folder(out):
        raise RunError(f"--out {why}; animations go elsewhere")
    cfg, _, frames = record_episodes(run_dir, worlds, episode_seed)
    paths = []
    for w in range(worlds):
        for ext in ("gif", "mp4"):
            paths.append(save_animation(frames[w], out / f"{cfg.experiment}_episode{episode_seed + w}.{ext}"))
    return paths
