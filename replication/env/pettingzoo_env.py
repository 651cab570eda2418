"""A PettingZoo ParallelEnv view of one battlefield world, for other libraries' trainers.

Actions are Box(0, 1, (5,)) vectors in openai MPE's convention (the movement command is
u = (a1 - a2, a3 - a4); entry 0 is no-op), observations are each agent's unpadded float32
observation (layout in ``world.obs_layout``). Episodes end by truncation after ``episode_len``
steps, as in MPE.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .config import ScenarioConfig, make_config
from .render import render_frame
from .world import BattlefieldEnv, relaxed_to_u


class BattlefieldParallelEnv(ParallelEnv):
    metadata = {"name": "battlefield_v0", "render_modes": ["rgb_array"], "render_fps": 10, "is_parallelizable": True}

    def __init__(self, cfg: ScenarioConfig, render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.cfg = cfg
        self.render_mode = render_mode
        self.world = BattlefieldEnv(cfg, n_worlds=1, seed=None)
        self.possible_agents = list(self.world.names)
        self.agents: list[str] = []
        self._obs_spaces = {
            name: spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
            for name, dim in zip(self.possible_agents, self.world.obs_dims)
        }
        self._act_spaces = {name: spaces.Box(0.0, 1.0, shape=(5,), dtype=np.float32) for name in self.possible_agents}

    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_spaces[agent]

    def _obs_dict(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {n: obs[0, i, : self.world.obs_dims[i]].astype(np.float32) for i, n in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is None and self.world.state is None:
            seed = np.random.SeedSequence().entropy  # unseeded first reset: fresh entropy
        obs = self.world.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return self._obs_dict(obs), {n: {} for n in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        a = np.zeros((1, self.world.n_agents, 5))
        for i, n in enumerate(self.possible_agents):
            if n in actions:
                a[0, i] = np.asarray(actions[n], dtype=np.float64).reshape(5)
        obs, rew, info = self.world.step(relaxed_to_u(a))
        done = bool(info["t"][0] >= self.cfg.episode_len)
        names = self.agents
        observations = self._obs_dict(obs)
        rewards = {n: float(rew[0, i]) for i, n in enumerate(self.possible_agents)}
        terms = {n: False for n in names}
        truncs = {n: done for n in names}
        infos = {
            n: {"contacts": int(info["contacts"][0, i]), "T": int(info["T"][0]), "Ta": int(info["Ta"][0]), "Tr": int(info["Tr"][0])}
            for i, n in enumerate(self.possible_agents)
        }
        if done:
            self.agents = []
        return observations, rewards, terms, truncs, infos

    def render(self):
        if self.render_mode is None:
            return None
        return render_frame(self.world)

    def state(self) -> np.ndarray:
        s = self.world.state
        return np.concatenate([s.agent_pos[0].ravel(), s.agent_vel[0].ravel(), s.landmark_pos[0].ravel()]).astype(np.float32)

    def close(self) -> None:
        pass


def parallel_env(render_mode: str | None = None, **config: Any) -> BattlefieldParallelEnv:
    """The PettingZoo entry point: ``parallel_env(n_deceivers=2, deceiver_reward="evade")``.

    Config keys are those of ``ScenarioConfig`` (``preset="simple_world_comm"`` selects MPE's scene).
    """
    return BattlefieldParallelEnv(make_config(**config), render_mode=render_mode)
