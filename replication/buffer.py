"""Episode replay buffer for MADDPG (the replay buffer D of paper eq. 2-3).

Transitions are stored as episodes, one episode per row, so that the next observation of step t is
simply slot t + 1 of the same row and is never stored twice:

    obs   (n_rows, T + 1, N, obs_pad) float32   slot t = observation before step t, slot T = final
    act   (n_rows, T,     N, act_dim) float32
    rew   (n_rows, T,     N)          float32
    done  (n_rows, T)                 float32

with T = episode_len (25 in MPE) and n_rows = capacity_transitions // T. For 8 agents, obs_pad 40,
act_dim 5 and 1e6 transitions this is 1.33 GB of observations + 0.19 GB of the rest.

Rows form a FIFO ring. ``start_episodes`` claims the next E rows (one per parallel world), evicting
the oldest episodes they held; ``add_step`` fills step t of those E rows. Valid transitions are the
T steps of every complete row plus the steps written so far in the current rows. Episodes must be
written in full (T steps) before the next ``start_episodes``: MPE episodes have a fixed length.

Differences from openai/maddpg's ReplayBuffer (a flat FIFO list of 1e6 transitions per agent):
eviction happens a whole episode-row at a time, so at capacity the buffer holds between
(n_rows - E) * T and n_rows * T valid transitions, and the same transitions are stored once for all
agents (openai's per-agent buffers hold identical indices, so that is a storage, not a semantic,
difference). Sampling is the same: each agent draws its own indices uniformly with replacement
(openai's make_index uses random.randint), here from an explicit numpy Generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class Batch:
    """Per-agent minibatches: agent i's critic and actor train on sample i (openai: each agent
    calls make_index on its own). Shapes: N = agents, B = batch size.

    obs:      (N_i, B, N_j, obs_pad) float32  all agents' observations in agent i's sample
    act:      (N_i, B, N_j, act_dim) float32  all agents' stored actions
    rew:      (N_i, B)               float32  agent i's own reward r_i (eq. 4)
    next_obs: (N_i, B, N_j, obs_pad) float32  x' of eq. 4
    done:     (N_i, B)               float32  1.0 where the episode terminated (0 in MPE)
    """

    obs: torch.Tensor
    act: torch.Tensor
    rew: torch.Tensor
    next_obs: torch.Tensor
    done: torch.Tensor


class EpisodeReplayBuffer:
    """FIFO ring of fixed-length episodes; see the module docstring for the layout."""

    def __init__(self, capacity_transitions: int, episode_len: int, n_agents: int, obs_pad: int, act_dim: int):
        self.T = int(episode_len)
        self.n_rows = int(capacity_transitions) // self.T
        if self.n_rows < 1:
            raise ValueError(f"capacity {capacity_transitions} holds no episode of {episode_len} steps")
        self.n_agents, self.obs_pad, self.act_dim = int(n_agents), int(obs_pad), int(act_dim)
        # np.zeros maps pages lazily: memory is committed only as rows are written.
        self.obs = np.zeros((self.n_rows, self.T + 1, self.n_agents, self.obs_pad), np.float32)
        self.act = np.zeros((self.n_rows, self.T, self.n_agents, self.act_dim), np.float32)
        self.rew = np.zeros((self.n_rows, self.T, self.n_agents), np.float32)
        self.done = np.zeros((self.n_rows, self.T), np.float32)
        self._reset_counters()

    def _reset_counters(self) -> None:
        self.start = 0       # first row of the current episodes
        self.n_cur = 0       # E: number of current rows, [start, start + E) mod n_rows
        self.steps = 0       # steps written in the current rows
        self.n_full = 0      # complete rows, the n_full rows just before `start` (ring order)
        self.high_water = 0  # rows ever written: [0, high_water) holds data
        self._rows = np.zeros(0, dtype=np.int64)

    # ------------------------------------------------------------------ writing
    def start_episodes(self, obs0: np.ndarray) -> None:
        """Claim E rows for E new episodes (evicting the oldest) and write their first observation.
        obs0: (E, N, obs_pad)."""
        e = obs0.shape[0]
        if e > self.n_rows:
            raise ValueError(f"{e} parallel episodes do not fit in {self.n_rows} rows")
        if 0 < self.steps < self.T:
            raise ValueError(f"current episodes have {self.steps} of {self.T} steps; write them in full")
        if self.steps == self.T:  # the current rows become complete
            self.n_full += self.n_cur
        self.start = (self.start + self.n_cur) % self.n_rows
        self.n_cur, self.steps = e, 0
        self.n_full = min(self.n_full, self.n_rows - e)  # the claimed rows were the oldest complete ones
        end = self.start + e
        self.high_water = self.n_rows if end >= self.n_rows else max(self.high_water, end)
        self._rows = (self.start + np.arange(e)) % self.n_rows
        self.obs[self._rows, 0] = obs0
        self.done[self._rows] = 0.0

    def add_step(self, t: int, act: np.ndarray, rew: np.ndarray, next_obs: np.ndarray, done: np.ndarray) -> None:
        """Write step t of the current episodes: act (E, N, act_dim), rew (E, N), next_obs
        (E, N, obs_pad) = observation after the step, done (E,)."""
        if t != self.steps or t >= self.T:
            raise ValueError(f"expected step {self.steps} (< {self.T}), got {t}")
        rows = self._rows
        self.act[rows, t] = act
        self.rew[rows, t] = rew
        self.obs[rows, t + 1] = next_obs
        self.done[rows, t] = done
        self.steps += 1

    def __len__(self) -> int:
        return self.n_full * self.T + self.n_cur * self.steps

    # ----------------------------------------------------------------- sampling
    def sample(self, rng: np.random.Generator, batch_size: int, n_agents: int) -> Batch:
        """Each of n_agents agents draws batch_size valid transitions uniformly with replacement.

        Random order: one call rng.integers(0, len(self), size=(n_agents, batch_size)); index k
        maps to complete row number k // T (oldest first), step k % T when k < n_full * T, and
        otherwise, with k' = k - n_full * T, to current row k' % E, step k' // E.
        """
        n_valid = len(self)
        if n_valid == 0:
            raise ValueError("empty replay buffer")
        k = rng.integers(0, n_valid, size=(n_agents, batch_size))
        full = k < self.n_full * self.T
        kc = k - self.n_full * self.T
        row_in_seq = np.where(full, k // self.T, self.n_full + kc % max(self.n_cur, 1))
        t = np.where(full, k % self.T, kc // max(self.n_cur, 1))
        row = (self.start - self.n_full + row_in_seq) % self.n_rows
        i_obs = (row * (self.T + 1) + t).ravel()
        i_tr = (row * self.T + t).ravel()
        n, d, a = self.n_agents, self.obs_pad, self.act_dim
        obs_flat = self.obs.reshape(-1, n * d)
        obs = np.take(obs_flat, i_obs, axis=0).reshape(n_agents, batch_size, n, d)
        next_obs = np.take(obs_flat, i_obs + 1, axis=0).reshape(n_agents, batch_size, n, d)
        act = np.take(self.act.reshape(-1, n * a), i_tr, axis=0).reshape(n_agents, batch_size, n, a)
        # agent i's own reward in agent i's own sample
        rew = self.rew.reshape(-1, n)[i_tr.reshape(n_agents, batch_size), np.arange(n_agents)[:, None]]
        done = np.take(self.done.reshape(-1), i_tr).reshape(n_agents, batch_size)
        return Batch(
            obs=torch.from_numpy(obs),
            act=torch.from_numpy(act),
            rew=torch.from_numpy(np.ascontiguousarray(rew, dtype=np.float32)),
            next_obs=torch.from_numpy(next_obs),
            done=torch.from_numpy(done),
        )

    # ------------------------------------------------------------------- resume
    def state_dict(self) -> dict[str, np.ndarray]:
        """Arrays of the rows written so far ([0, high_water)) plus the counters, for exact resume.

        The arrays are views into the buffer (a full buffer is 1.5 GB: no copy is made), so save
        them before the buffer is written again."""
        h = self.high_water
        counters = [self.n_rows, self.T, self.start, self.n_cur, self.steps, self.n_full, h]
        return {
            "obs": self.obs[:h],
            "act": self.act[:h],
            "rew": self.rew[:h],
            "done": self.done[:h],
            "counters": np.asarray(counters, dtype=np.int64),
        }

    def load_state_dict(self, sd: dict[str, np.ndarray]) -> None:
        n_rows, T, start, n_cur, steps, n_full, h = (int(x) for x in np.asarray(sd["counters"]))
        if (n_rows, T) != (self.n_rows, self.T):
            raise ValueError(f"buffer shape mismatch: saved {(n_rows, T)}, have {(self.n_rows, self.T)}")
        old_h = self.high_water
        for name in ("obs", "act", "rew", "done"):
            arr = getattr(self, name)
            arr[:h] = np.asarray(sd[name])
            if old_h > h:  # clear rows this buffer wrote before; untouched pages stay uncommitted
                arr[h:old_h] = 0
        self.start, self.n_cur, self.steps, self.n_full, self.high_water = start, n_cur, steps, n_full, h
        self._rows = (self.start + np.arange(self.n_cur)) % self.n_rows
