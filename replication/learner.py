"""The training step: MADDPG over batches of parallel worlds, and the state that makes it resumable.

Episodes are numbered in the order they start; a batch of ``n_worlds`` episodes starts together
and is played step by step in parallel. After each vector step the E new transitions enter the
shared replay buffer, and one update round of all agents happens for every ``update_every``
transitions once the buffer holds ``learning_starts`` (openai/maddpg's ratio, whatever E).

The learner holds every random stream of the run (replication.seeding). ``state`` and
``load_state`` capture and restore all of it at a batch boundary, so a resumed run equals an
uninterrupted one byte for byte (tests/test_train.py). Files are written by replication.rundir.
"""

from __future__ import annotations

import numpy as np
import torch

from replication.buffer import EpisodeReplayBuffer
from replication.actions import action_type
from replication.env.world import BattlefieldEnv
from replication.maddpg import MADDPG, retain_freed_memory
from replication.metrics import EpisodeStats
from replication.policy import policy_bytes, policy_info
from replication.runconfig import RunConfig
from replication.seeding import int_seed, seed_streams

THREADS = 1
"""Torch threads of a run: results on CPU are bit-identical only at a fixed thread count."""


class Learner:
    """Model, replay buffer, random streams and counters of one training run."""

    def __init__(self, cfg: RunConfig):
        torch.set_num_threads(THREADS)
        retain_freed_memory()  # the update's temporaries stay mapped (faster; results unchanged)
        self.cfg = cfg
        streams = seed_streams(cfg.seed)
        self.env_rng = np.random.default_rng(streams["env"])
        self.replay_rng = np.random.default_rng(streams["replay"])
        self.noise_gen = torch.Generator().manual_seed(int_seed(streams["noise"]))
        probe = BattlefieldEnv(cfg.scenario, n_worlds=1, seed=None)
        self.names, self.obs_dims, self.obs_pad = probe.names, probe.obs_dims, probe.obs_pad
        self.actions = action_type(cfg.maddpg.action_type)
        self.act_dim = self.actions.dim
        self.model = MADDPG(self.obs_dims, self.act_dim, cfg.maddpg, seed=int_seed(streams["init"]))
        self.buffer = EpisodeReplayBuffer(cfg.maddpg.buffer_size, cfg.scenario.episode_len, probe.n_agents, self.obs_pad, self.act_dim)
        self.envs: dict[int, BattlefieldEnv] = {}
        self.episode = self.transitions = self.updates = 0

    def env(self, n_worlds: int) -> BattlefieldEnv:
        if n_worlds not in self.envs:
            self.envs[n_worlds] = BattlefieldEnv(self.cfg.scenario, n_worlds=n_worlds, seed=None)
        return self.envs[n_worlds]

    def policy_bytes(self) -> bytes:
        """The bytes of the run's policy file (replication.policy): the current actors."""
        return policy_bytes(self.model.actor_state_dict(), policy_info(self.names, self.obs_dims, self.cfg))

    def run_batch(self) -> EpisodeStats:
        """Play one batch of parallel episodes with exploration, storing and learning as it goes."""
        cfg = self.cfg
        E = min(cfg.run.n_worlds, cfg.episodes - self.episode)
        env = self.env(E)
        obs = env.reset(rng=self.env_rng).astype(np.float32)  # every batch size draws from the run's one stream
        self.buffer.start_episodes(obs)
        stats = EpisodeStats(env, self.episode)
        done = np.zeros(E, dtype=np.float32)
        m = cfg.maddpg
        for t in range(cfg.scenario.episode_len):
            with torch.no_grad():
                a = self.model.act(torch.from_numpy(obs).transpose(0, 1), explore=True, noise_gen=self.noise_gen)
            act = a.transpose(0, 1).contiguous().numpy()  # (E, N, act_dim)
            next_obs, reward, info = env.step(self.actions.command(act))
            obs = next_obs.astype(np.float32)
            self.buffer.add_step(t, act, reward.astype(np.float32), obs, done)
            stats.add(reward, info)
            before, self.transitions = self.transitions, self.transitions + E
            if len(self.buffer) >= m.learning_starts:
                for _ in range(self.transitions // m.update_every - before // m.update_every):
                    self.model.update(self.buffer.sample(self.replay_rng, m.batch_size, env.n_agents), self.noise_gen)
                    self.updates += 1
        self.episode += E
        return stats

    @property
    def done(self) -> bool:
        return self.episode >= self.cfg.episodes

    # ----------------------------------------------------------------- state
    def state(self) -> tuple[dict[str, torch.Tensor], dict[str, np.ndarray], dict]:
        """(tensors, arrays, scalars): model and optimizer with the noise generator's state, the
        replay buffer's arrays, and counters with the numpy generators' states (JSON-able)."""
        tensors = {f"model.{k}": v.contiguous() for k, v in self.model.state_dict().items()}
        tensors["noise_gen_state"] = self.noise_gen.get_state()
        scalars = {
            "episode": self.episode, "transitions": self.transitions, "updates": self.updates,
            "env_rng": self.env_rng.bit_generator.state, "replay_rng": self.replay_rng.bit_generator.state,
        }
        return tensors, self.buffer.state_dict(), scalars

    def load_state(self, tensors: dict[str, torch.Tensor], arrays: dict[str, np.ndarray], scalars: dict) -> None:
        tensors = dict(tensors)
        self.noise_gen.set_state(tensors.pop("noise_gen_state"))
        self.model.load_state_dict({k[len("model."):]: v for k, v in tensors.items()})
        self.buffer.load_state_dict(arrays)
        self.env_rng.bit_generator.state = scalars["env_rng"]
        self.replay_rng.bit_generator.state = scalars["replay_rng"]
        self.episode, self.transitions, self.updates = scalars["episode"], scalars["transitions"], scalars["updates"]
