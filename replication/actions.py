"""The action type of a run, in one object: its width, the env's movement command from an action,
and the noise-free action of a trained actor.

"gumbel" (the paper's, openai/maddpg's): 5 logits; exploration samples a Gumbel-softmax; the
noise-free action is the softmax; the movement command is (a1 - a2, a3 - a4) (MPE).
"gaussian" (option only): a 2-D tanh action, used as the movement command itself.
The exploration noise and the policy gradient of each type are the algorithm's (replication.maddpg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from replication.env.world import relaxed_to_u
from replication.maddpg import softmax_last


@dataclass(frozen=True)
class ActionType:
    name: str
    dim: int
    """Width of an agent's action vector."""

    def command(self, action: np.ndarray) -> np.ndarray:
        """Actions (..., dim) -> the env's movement command u (..., 2), float64."""
        a = np.asarray(action, dtype=np.float64)
        return a if self.name == "gaussian" else relaxed_to_u(a)

    def noise_free(self, out: torch.Tensor) -> torch.Tensor:
        """An actor's last-layer output (..., dim) -> its noise-free action."""
        return torch.tanh(out) if self.name == "gaussian" else softmax_last(out)


ACTION_TYPES = {"gumbel": ActionType("gumbel", 5), "gaussian": ActionType("gaussian", 2)}


def action_type(name: str) -> ActionType:
    if name not in ACTION_TYPES:
        raise ValueError(f"action_type must be one of {tuple(ACTION_TYPES)}, got {name!r}")
    return ACTION_TYPES[name]
