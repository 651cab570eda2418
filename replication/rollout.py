"""Test episodes: the final policies played without learning or exploration noise (Table 2).

Start states come from a generator the caller passes (a run's ``test`` stream); batches of up to
``n_worlds`` episodes are played in parallel.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import pandas as pd

from replication.env.world import BattlefieldEnv
from replication.metrics import EpisodeStats
from replication.policy import Policy
from replication.runconfig import RunConfig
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
