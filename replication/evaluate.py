"""Test episodes of a finished run (the paper's Table 2 protocol) and rendered episodes.

``test`` plays the final policies without learning or exploration noise for a number of episodes
(1,000 in the paper) from start states drawn from the run's own test stream, and writes
``test_episodes.csv.gz`` (the per-episode log, same columns as training) and ``test_stats.json``
(T, Ta, Ta/T, Tr summed over the test episodes, plus mean returns per role). ``render`` writes a
GIF and an MP4 of test episodes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from replication.env.render import render_frame, save_animation
from replication.env.world import BattlefieldEnv, relaxed_to_u
from replication.experiments import RunConfig
from replication.policy import Policy
from replication.provenance import atomic_write_bytes, atomic_write_json
from replication.train import CONFIG, MANIFEST, POLICY, EpisodeStats, RunError, gzip_bytes, seed_streams, write_manifest

TEST_LOG, TEST_STATS = "test_episodes.csv.gz", "test_stats.json"


def load_run(run_dir: Path) -> tuple[RunConfig, Policy]:
    run_dir = Path(run_dir)
    if not (run_dir / MANIFEST).exists() or not (run_dir / POLICY).exists():
        raise RunError(f"{run_dir} holds no finished run (no {MANIFEST} / {POLICY})")
    cfg = RunConfig.from_dict(json.loads((run_dir / CONFIG).read_text()))
    return cfg, Policy(run_dir / POLICY)


def play(cfg: RunConfig, policy: Policy, episodes: int, rng: np.random.Generator, n_worlds: int = 100, frames_of: int | None = None):
    """Play noise-free episodes in batches; returns the per-episode log (DataFrame) and, if
    ``frames_of`` is set, the frames of that many worlds of the first batch."""
    parts, frames = [], []
    done = 0
    while done < episodes:
        E = min(n_worlds, episodes - done)
        env = BattlefieldEnv(cfg.scenario, n_worlds=E, seed=None)
        env.rng = rng
        obs = env.reset()
        stats = EpisodeStats(env, done)
        record = frames_of if (frames_of and done == 0) else 0
        if record:
            frames.append([render_frame(env, w) for w in range(min(record, E))])
        for _ in range(cfg.scenario.episode_len):
            act = policy.act_batch(obs).astype(np.float64)
            u = act if policy.action_type == "gaussian" else relaxed_to_u(act)
            obs, reward, info = env.step(u)
            stats.add(reward, info)
            if record:
                frames.append([render_frame(env, w) for w in range(min(record, E))])
        parts.append(pd.DataFrame(stats.columns()))
        done += E
    return pd.concat(parts, ignore_index=True), frames


def summarize(log: pd.DataFrame) -> dict:
    """Sums of T, Ta, Tr over the episodes, Ta/T, and mean return per agent."""
    T, Ta, Tr = (int(log[k].sum()) for k in ("T", "Ta", "Tr"))
    out = {"episodes": len(log), "T": T, "Ta": Ta, "Tr": Tr, "Ta_over_T": (Ta / T) if T else None}
    out["mean_return"] = {c.split("/", 1)[1]: float(log[c].mean()) for c in log.columns if c.startswith("return/")}
    out["lured"] = float(log["lured"].mean())
    if log["deceiver_distance"].notna().any():
        out["deceiver_distance"] = float(log["deceiver_distance"].mean())
    return out


def test_run(run_dir: Path, episodes: int = 1000) -> dict:
    """Play ``episodes`` test episodes of a finished run; write the test log and statistics."""
    run_dir = Path(run_dir)
    cfg, policy = load_run(run_dir)
    if episodes < 1:
        raise RunError(f"--episodes must be >= 1, got {episodes}")
    rng = np.random.default_rng(seed_streams(cfg.seed)["test"])
    log, _ = play(cfg, policy, episodes, rng)
    stats = summarize(log)
    csv = log.to_csv(index=False, float_format="%.6g", lineterminator="\n").encode()
    atomic_write_bytes(run_dir / TEST_LOG, gzip_bytes(csv))
    atomic_write_json(run_dir / TEST_STATS, stats)
    write_manifest(run_dir, cfg, {"test": {"episodes": episodes, "command": f"python -m replication test {run_dir} --episodes {episodes}"}})
    return stats


def render_run(run_dir: Path, out: Path | None = None, worlds: int = 1, episode_seed: int = 0) -> list[Path]:
    """GIF and MP4 of test episodes (0.1 s per step) of a finished run."""
    run_dir = Path(run_dir)
    cfg, policy = load_run(run_dir)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 7, episode_seed]))
    _, frames = play(cfg, policy, worlds, rng, n_worlds=worlds, frames_of=worlds)
    out = Path(out) if out else run_dir / "episodes"
    paths = []
    for w in range(worlds):
        seq = [step[w] for step in frames]
        for ext in ("gif", "mp4"):
            paths.append(save_animation(seq, out / f"{cfg.experiment}_episode{episode_seed + w}.{ext}"))
    return paths
