"""Final policies: load a run's actors and play them (noise-free), from PettingZoo or in batch.

>>> policy = replication.load_policy("data/main")   # checks the run's files first (replication.rundir)
>>> env = replication.env.parallel_env(**policy.scenario)
>>> obs, _ = env.reset(seed=0)
>>> actions = policy(obs)          # {agent: action (5,) float32}, softmax of the actor's logits
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from safetensors import safe_open
from safetensors.torch import load_file, save

from replication.actions import action_type
from replication.maddpg import LAYER_NAMES, actor_forward


class Policy:
    """The final actors of a run as a callable from an observation dict to an action dict."""

    def __init__(self, path: str | Path):
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no policy file at {path}")
        with safe_open(str(path), framework="pt") as f:
            meta = json.loads((f.metadata() or {}).get("policy", "{}"))
        if "agents" not in meta:
            raise ValueError(f"{path} is not a policy file of this archive (no 'policy' metadata)")
        self.agents: list[str] = meta["agents"]
        self.obs_dims: list[int] = meta["obs_dims"]
        self.action_type: str = meta["action_type"]
        self.actions = action_type(self.action_type)
        self.scenario: dict = meta["scenario"]
        self.experiment, self.seed = meta["experiment"], meta["seed"]
        tensors = load_file(str(path))
        self.params = [tensors[f"actor.{n}"] for n in LAYER_NAMES]
        self.obs_pad = self.params[0].shape[1]

    @torch.no_grad()
    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """Padded observations (E, N, obs_pad) -> noise-free actions (E, N, act_dim) float32."""
        x = torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)).transpose(0, 1).contiguous()
        out = actor_forward(self.params, x)[2]
        return self.actions.noise_free(out).transpose(0, 1).contiguous().numpy()

    def __call__(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions for the agents present in ``observations`` (a PettingZoo observation dict). An
        environment whose agents are not among the policy's, or whose observations are wider than
        the policy was trained on, is refused (ValueError naming the difference): another scene's
        layout would be read silently wrong."""
        unknown = sorted(set(observations) - set(self.agents))
        wrong = [f"{name} ({np.shape(observations[name])[-1]} wide, trained on {self.obs_dims[i]})"
                 for i, name in enumerate(self.agents)
                 if name in observations and np.shape(observations[name])[-1] != self.obs_dims[i]]
        if unknown or wrong:
            raise ValueError(f"this policy ({self.experiment}, agents {', '.join(self.agents)}) does not fit the "
                             f"environment: " + "; ".join([*(["unknown agents " + ", ".join(unknown)] if unknown else []),
                                                          *(["observations of " + ", ".join(wrong)] if wrong else [])]))
        obs = np.zeros((1, len(self.agents), self.obs_pad), dtype=np.float32)
        for i, name in enumerate(self.agents):
            if name in observations:
                o = np.asarray(observations[name], dtype=np.float32)
                obs[0, i, : o.shape[0]] = o
        act = self.act_batch(obs)[0]
        return {name: act[i] for i, name in enumerate(self.agents) if name in observations}


def policy_info(names, obs_dims, cfg) -> dict:
    """The metadata of a run's policy file (``cfg``: its RunConfig)."""
    return {"agents": list(names), "obs_dims": list(obs_dims), "action_type": cfg.maddpg.action_type,
            "experiment": cfg.experiment, "seed": cfg.seed, "scenario": cfg.to_dict()["scenario"]}


def policy_bytes(actor_tensors: dict[str, torch.Tensor], info: dict) -> bytes:
    """A policy file's bytes: the actors' tensors and ``info`` (agents, obs_dims, action_type,
    experiment, seed, scenario) as one JSON metadata key (safetensors does not keep the order of
    several)."""
    meta = {"policy": json.dumps(info, sort_keys=True)}
    return save({k: v.contiguous() for k, v in actor_tensors.items()}, metadata=meta)
