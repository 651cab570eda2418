"""Test episodes of a finished run (the paper's Table 2 protocol) and rendered episodes.

``test`` plays the final policies without learning or exploration noise for a number of episodes
(1,000 in the paper) from start states drawn from the run's own test stream, and writes
``test_episodes.csv.gz`` (the per-episode log, same columns as training) and ``test_stats.json``
(T, Ta, Ta/T, Tr summed over the test episodes, plus mean returns per role). A run whose test
episodes are already recorded is sealed: testing it again writes into another folder (``out``).
``render`` writes a GIF and an MP4 of test episodes, never into the run folder.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from replication import rundir as R
from replication.env.render import render_frame, save_animation
from replication.metrics import frame_csv_bytes, gzip_bytes, summarize
from replication.provenance import atomic_write_bytes, atomic_write_json
from replication.rollout import play, play_test_episodes
from replication.rundir import RunError, load_run

RENDER_DIR = Path("scratch/render")


def test_run(run_dir: Path, episodes: int = 1000, out: Path | None = None) -> dict:
    """Play ``episodes`` test episodes of a finished run. Into the run folder (recorded in its
    manifest) unless the folder is sealed or ``out`` is given: then into ``out`` only."""
    run_dir = Path(run_dir)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise RunError(f"--episodes must be >= 1, got {episodes}")
    dest = Path(out) if out is not None else run_dir
    in_place = dest.resolve() == run_dir.resolve()
    if in_place and R.is_tested(run_dir):
        raise RunError(f"{run_dir} already holds its test episodes (a published run is read-only); "
                       "give --out FOLDER (another folder) to play them elsewhere")
    if dest.exists() and not dest.is_dir():
        raise RunError(f"--out {dest} is a file, not a folder")
    cfg, policy = load_run(run_dir)
    with R.lock(dest, "folder"):
        log = play_test_episodes(cfg, policy, episodes)
        stats = summarize(log)
        atomic_write_bytes(dest / R.TEST_LOG, gzip_bytes(frame_csv_bytes(log)))
        atomic_write_json(dest / R.TEST_STATS, stats)
        if in_place:
            R.write_manifest(run_dir, cfg, {"test": {"episodes": episodes,
                                                     "command": f"python -m replication test {run_dir} --episodes {episodes}"}})
    return stats


def record_episodes(run_dir: Path, worlds: int = 1, episode_seed: int = 0):
    """Play ``worlds`` test episodes of a finished run from the start states numbered
    ``episode_seed``, ...; returns (config, per-episode log, frames per episode)."""
    for name, value, low in (("--episodes", worlds, 1), ("--first", episode_seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise RunError(f"{name} must be >= {low}, got {value}")
    cfg, policy = load_run(run_dir)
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
    cfg, _, frames = record_episodes(run_dir, worlds, episode_seed)
    paths = []
    for w in range(worlds):
        for ext in ("gif", "mp4"):
            paths.append(save_animation(frames[w], out / f"{cfg.experiment}_episode{episode_seed + w}.{ext}"))
    return paths
