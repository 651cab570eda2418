"""Test episodes: the final policies played without learning or exploration noise (Table 2).

Start states come from a generator the caller passes (a run's ``test`` stream); batches of up to
``n_worlds`` episodes are played in parallel. ``test_outputs`` makes the bytes of every file the
test phase publishes, so that all of them are decided inside the code version.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd

from replication.env.world import BattlefieldEnv, snapshot
from replication.metrics import EpisodeStats, frame_csv_bytes, gzip_bytes, reach_frame, summarize
from replication.policy import Policy
from replication.runconfig import RunConfig, json_bytes
from replication.seeding import seed_streams


def play(cfg: RunConfig, policy: Policy, episodes: int, rng: np.random.Generator, n_worlds: int = 100,
         on_step: Callable[[BattlefieldEnv], None] | None = None, reach: list | None = None) -> pd.DataFrame:
    """Play ``episodes`` noise-free episodes; returns the per-episode log (replication.metrics).

    ``on_step(env)`` is called after the first batch's reset and after each of its steps (used to
    record positions). If ``reach`` is a list, each batch's ``EpisodeStats.reach()`` table is
    appended to it."""
    parts = []
    done = 0
    while done < episodes:
        E = min(n_worlds, episodes - done)
        env = BattlefieldEnv(cfg.scenario, n_worlds=E, seed=None)
        obs = env.reset(rng=rng)
        stats = EpisodeStats(env, done)
        watch = on_step if done == 0 else None
        if watch:
            watch(env)
        for _ in range(cfg.scenario.episode_len):
            obs, reward, info = env.step(policy.actions.command(policy.act_batch(obs)))
            stats.add(reward, info)
            if watch:
                watch(env)
        parts.append(pd.DataFrame(stats.columns()))
        if reach is not None:
            reach.append(pd.DataFrame(stats.reach()))
        done += E
    return pd.concat(parts, ignore_index=True)


def play_test_episodes(cfg: RunConfig, policy: Policy, episodes: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The run's test episodes (Table 2 protocol): start states from its own ``test`` stream.
    Returns the per-episode log and the reach table (``EpisodeStats.reach``: episode, Tr,
    first_reach)."""
    reach: list = []
    log = play(cfg, policy, episodes, np.random.default_rng(seed_streams(cfg.seed)["test"]), reach=reach)
    return log, pd.concat(reach, ignore_index=True)


RENDER_EPISODES = 1
"""Episodes of the rendering stream whose positions a tested run records (episode seeds 0, ...)."""


def _plain(v):
    v = v.item() if hasattr(v, "item") else v
    return None if isinstance(v, float) and np.isnan(v) else v


def trajectory(cfg: RunConfig, policy: Policy, episode_seed: int = 0) -> dict:
    """One noise-free episode of the rendering stream (start state from SeedSequence([seed, 7,
    episode_seed])): the landmarks, agent names, roles and radii, the positions after the reset and
    after every step, and the episode's log row (None for an empty value)."""
    positions, snap, names = [], {}, []

    def watch(env):
        snap.update(snapshot(env, 0))
        names[:] = env.names
        positions.append([p for _, p, _ in snap["agents"]])

    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 7, episode_seed]))
    log = play(cfg, policy, 1, rng, n_worlds=1, on_step=watch)
    return {"episode_seed": episode_seed, "names": list(names), "roles": [r for r, _, _ in snap["agents"]],
            "radii": [a for _, _, a in snap["agents"]], "landmarks": snap["landmarks"], "positions": positions,
            "log": {k: _plain(v) for k, v in log.iloc[0].items()}}


@dataclass(frozen=True)
class TestOutputs:
    """The bytes of the files a run's test phase publishes (replication.runfiles names them:
    TEST_LOG, TEST_STATS, TEST_REACH, TRAJECTORIES), and the statistics."""

    log: bytes
    stats: bytes
    reach: bytes
    trajectories: bytes
    summary: dict


def test_outputs(cfg: RunConfig, policy: Policy, episodes: int) -> TestOutputs:
    """Play the run's ``episodes`` test episodes and the rendering stream's first
    ``RENDER_EPISODES``; the bytes of every test-phase file."""
    log, reach = play_test_episodes(cfg, policy, episodes)
    stats = summarize(log)
    trajectories = {
        "stream": "rendering stream: start states from SeedSequence([seed, 7, episode_seed]), one episode each",
        "units": "positions and radii in world units; positions[step][agent] = [x, y], step 0 = the reset",
        "episodes": [trajectory(cfg, policy, k) for k in range(RENDER_EPISODES)]}
    return TestOutputs(gzip_bytes(frame_csv_bytes(log)), json_bytes(stats), gzip_bytes(frame_csv_bytes(reach_frame(reach))),
                       json_bytes(trajectories), stats)
