"""The battlefield environment: configuration, vectorized worlds, rewards, rendering, PettingZoo view."""

from .config import ConfigError, ScenarioConfig, make_config
from .pettingzoo_env import BattlefieldParallelEnv, parallel_env
from .render import render_frame, save_animation
from .rewards import TERMS, bound
from .world import ROLES, BattlefieldEnv, WorldState, agent_names, agent_roles, obs_layout, relaxed_to_u

__all__ = [
    "BattlefieldEnv", "BattlefieldParallelEnv", "ConfigError", "ROLES", "ScenarioConfig", "TERMS", "WorldState",
    "agent_names", "agent_roles", "bound", "make_config", "obs_layout", "parallel_env", "relaxed_to_u",
    "render_frame", "save_animation",
]
