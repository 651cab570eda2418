"""Scenario configuration: every count, size, speed and reward constant of the battlefield.

One frozen dataclass holds the whole scene. The paper's scene is the default; the preset
``simple_world_comm`` is MPE's scenario of that name (MPE2 constants, signs included) expressed in
the same fields, so both run through the same code. Where each default comes from is written beside
it (paper, MPE, or our choice) and collected in ``paper/constants.md``.

Symbols follow the paper's eqs. 5-7: ``a, c`` (defenders), ``b, c', b', c'', b''`` (attackers),
``h1, alpha1, f1, alpha2, h2, f2, c''', b'''`` (deceivers). Distances are in world units (the arena
is about [-1, 1]^2), times in seconds, rewards per step.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

PRESETS = ("paper", "simple_world_comm")
DECEIVER_REWARDS = ("deception", "evade", "none")
INTEGRATORS = ("mpe", "mpe2")
TARGET_CONTACTS = ("attacker", "defender")
DEFENDER_SPAWNS = ("uniform", "near_targets")
DECEIVER_MOTIONS = ("learned", "still")
DEFENDER_VIEWS = ("by_role", "nearest_first")


class ConfigError(ValueError):
    """A scenario configuration that names an unknown key or holds a value out of range."""


@dataclass(frozen=True)
class ScenarioConfig:
    """The full description of one battlefield scene (see module docstring)."""

    preset: str = "paper"
    """Which scene these defaults describe: "paper" or "simple_world_comm" (MPE's scenario)."""

    # --- counts (paper section 5.1) ---
    n_commanders: int = 1
    """Defenders with a global view (MPE's "leader"); 0 or 1. Paper: 1."""
    n_guardians: int = 2
    """Ordinary defenders, blinded by forests. Paper: 2."""
    n_attackers: int = 2
    """Attacking-team agents that try to reach targets. Paper: 2."""
    n_deceivers: int = 3
    """Attacking-team agents that lure defenders (N_d). Paper: 3 in the main runs, 0..4 in the sweep."""
    max_deceivers: int = 4
    """Largest N_d this configuration accepts (the paper's sweep goes to 4)."""
    n_targets: int = 2
    """Targets ("food" in MPE). Paper: 2."""
    n_obstacles: int = 1
    """Impassable landmarks. Paper: 1."""
    n_forests: int = 2
    """Forests that hide what is inside from what is outside. Paper: 2."""

    # --- world and physics (MPE core) ---
    episode_len: int = 25
    """Steps per episode (paper section 5.1)."""
    dt: float = 0.1
    """Seconds per step (paper section 5.1)."""
    damping: float = 0.25
    """Velocity damping per step (MPE)."""
    contact_force: float = 100.0
    """Contact stiffness k (MPE)."""
    contact_margin: float = 1e-3
    """Softplus margin m of the contact force (MPE)."""
    integrator: str = "mpe"
    """"mpe": velocity then position (openai MPE, the paper's era); "mpe2": position first (Farama MPE2)."""
    agent_spawn: float = 1.0
    """Agents start uniform in [-agent_spawn, agent_spawn]^2 (MPE)."""
    landmark_spawn: float = 0.9
    """Landmarks start uniform in [-landmark_spawn, landmark_spawn]^2 (MPE)."""

    # --- entity sizes (radii), accelerations, speed limits (MPE simple_world_comm) ---
    defender_size: float = 0.075
    """Radius of commander and guardians, l' in eq. 5 (MPE adversary)."""
    attacker_size: float = 0.045
    """Radius of attackers and deceivers, l in eq. 5 (MPE good agent)."""
    target_size: float = 0.03
    """Radius of a target, l'' in eq. 6 (MPE food)."""
    obstacle_size: float = 0.2
    """Radius of the obstacle (MPE landmark)."""
    forest_size: float = 0.3
    """Radius of a forest (MPE forest)."""
    defender_accel: float = 3.0
    """Force per unit action of defenders (MPE adversary)."""
    attacker_accel: float = 4.0
    """Force per unit action of attackers and deceivers (MPE good agent)."""
    defender_max_speed: float = 1.0
    """Speed limit of defenders (MPE adversary)."""
    attacker_max_speed: float = 1.3
    """Speed limit of attackers and deceivers (MPE good agent)."""

    # --- defenders, eq. 5 ---
    a: float = -0.1
    """a: defender reward per unit distance to the nearest attacking agent (MPE shaping, -0.1)."""
    c: float = 5.0
    """c: defender reward per defender-attacking agent contact pair, summed over the team (MPE +5)."""

    # --- attackers, eq. 6 ---
    b: float = -1.0
    """b: attacker reward per unit distance to its nearest target (ours; MPE's -0.05 too weak to learn)."""
    c_prime: float = 10.0
    """c': attacker reward per target touched (ours; MPE food +2)."""
    b_prime: float = -0.02
    """b': reward per unit std over attackers of their nearest-target distance (ours, new term)."""
    c_dprime: float = -5.0
    """c'': attacker reward per defender in contact (MPE good agent -5)."""
    b_dprime: float = 0.01
    """b'': attacker reward per unit distance to its nearest defender (paper: positive; ours 0.01)."""

    target_contact: str = "attacker"
    """Radius sum that makes an attacker-target contact (r_j2 of eq. 6, and Tr): "attacker" is
    l + l'' = attacker_size + target_size (ours, MPE's food rule); "defender" is eq. 6 read literally,
    l' + l'' = defender_size + target_size."""
    defender_spawn: str = "uniform"
    """Defender start states: "uniform" as every agent (MPE); "near_targets": defender i starts in a
    square of half-width near_target_spread around target i mod n_targets (the paper's "mobile
    defence units near important targets"; sensitivity study only)."""
    near_target_spread: float = 0.15
    """Half-width of the start square around a target when defender_spawn == "near_targets"."""

    # --- deceivers, eq. 7 ---
    deceiver_reward: str = "deception"
    """"deception": eq. 7; "evade": the controlled experiment (contact penalty + evasion only);
    "none": no reward at all but the boundary term (deceivers as extra bodies; ablation only)."""
    deceiver_motion: str = "learned"
    """"learned": deceivers move by their policies; "still": their movement command is always zero,
    so they stay where they start unless pushed (inert bodies; paper/headroom.md, part 2 only)."""
    h1: float = 1.0
    """h1: height of the Gaussian bump of eq. 7 (ours)."""
    alpha1: float = 10.0
    """alpha1: sharpness of the Gaussian bump (ours)."""
    f1: float = 0.3
    """f1: distance at which the Gaussian bump peaks (ours; ~2.5 contact radii)."""
    alpha2: float = 0.02
    """alpha2: weight of the quadratic pull of eq. 7 (ours)."""
    h2: float = 1.0
    """h2: offset of the quadratic pull (ours)."""
    f2: float = 0.3
    """f2: distance at which the quadratic pull peaks (ours)."""
    c_tprime: float = -5.0
    """c''': deceiver reward per defender in contact (as c'')."""
    b_tprime: float = 0.05
    """b''': deceiver reward per unit distance to its nearest attacker (ours)."""
    b_evade: float = 0.05
    """Controlled run only: deceiver reward per unit distance to its nearest defender (ours)."""

    # --- what defenders see, not in the paper ---
    defender_view: str = "by_role"
    """"by_role": a defender's entries of the attacking agents (relative positions and velocities)
    come in agent order, attackers then deceivers (MPE); "nearest_first": in every defender's
    observation they are sorted by distance to that defender, agents it cannot see last, so no
    entry tells a deceiver from an attacker (hidden roles; paper/headroom.md, part 3 only)."""

    # --- attacking team, not in the paper ---
    boundary_coef: float = 2.0
    """Attacking agents lose boundary_coef * bound(|x|) per axis (MPE keeps agents in the arena)."""

    def __post_init__(self) -> None:
        _validate(self)

    # --- derived counts ---
    @property
    def n_defenders(self) -> int:
        return self.n_commanders + self.n_guardians

    @property
    def n_attacking(self) -> int:
        """Attackers plus deceivers (the attacking team)."""
        return self.n_attackers + self.n_deceivers

    @property
    def n_agents(self) -> int:
        return self.n_defenders + self.n_attacking

    @property
    def n_landmarks(self) -> int:
        return self.n_obstacles + self.n_targets + self.n_forests

    def replace(self, **changes: Any) -> "ScenarioConfig":
        """A copy with some fields changed (validated, unknown keys rejected)."""
        return make_config(**{**self.to_dict(), **changes})

    def to_dict(self) -> dict[str, Any]:
        """All fields, except those of ``LATER_FIELDS`` at their default: a scene written before
        such a field existed keeps its exact serialized form (and configuration digest)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if not (k in LATER_FIELDS and v == LATER_FIELDS[k])}


# Constants of MPE2's simple_world_comm (mpe2 1.1.1, simple_world_comm.py): 4 adversaries of
# which one leader, 2 good agents, food reward +2, food distance -0.05, no deceivers.
_SIMPLE_WORLD_COMM = dict(
    preset="simple_world_comm",
    n_commanders=1,
    n_guardians=3,
    n_attackers=2,
    n_deceivers=0,
    a=-0.1,
    c=5.0,
    b=-0.05,
    c_prime=2.0,
    b_prime=0.0,
    c_dprime=-5.0,
    b_dprime=0.0,
)

# Fields added after the first published runs, with the default that reproduces those runs.
LATER_FIELDS = {"target_contact": "attacker", "defender_spawn": "uniform", "near_target_spread": 0.15,
                "deceiver_motion": "learned", "defender_view": "by_role"}

_INT_FIELDS = {f.name for f in dataclasses.fields(ScenarioConfig) if f.type in ("int", int)}
_STR_CHOICES = {"preset": PRESETS, "deceiver_reward": DECEIVER_REWARDS, "integrator": INTEGRATORS,
                "target_contact": TARGET_CONTACTS, "defender_spawn": DEFENDER_SPAWNS,
                "deceiver_motion": DECEIVER_MOTIONS, "defender_view": DEFENDER_VIEWS}
_POSITIVE = {
    "dt", "defender_size", "attacker_size", "target_size", "obstacle_size", "forest_size",
    "defender_accel", "attacker_accel", "defender_max_speed", "attacker_max_speed",
    "contact_force", "contact_margin", "agent_spawn", "landmark_spawn", "near_target_spread",
}


def field_names() -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(ScenarioConfig))


def make_config(**kwargs: Any) -> ScenarioConfig:
    """Build a validated ScenarioConfig from a preset name and overrides.

    ``make_config(preset="simple_world_comm", integrator="mpe2")`` starts from the preset's values
    and applies the overrides; unknown keys raise ConfigError naming them and the allowed keys.
    """
    unknown = sorted(set(kwargs) - set(field_names()))
    if unknown:
        raise ConfigError(
            f"unknown scenario config key(s) {unknown}; allowed keys: {', '.join(field_names())}"
        )
    preset = kwargs.get("preset", "paper")
    if preset not in PRESETS:
        raise ConfigError(f"preset must be one of {PRESETS}, got {preset!r}")
    base: dict[str, Any] = dict(_SIMPLE_WORLD_COMM) if preset == "simple_world_comm" else {}
    base.update(kwargs)
    return ScenarioConfig(**base)


def _validate(cfg: ScenarioConfig) -> None:
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if f.name in _STR_CHOICES:
            if value not in _STR_CHOICES[f.name]:
                raise ConfigError(f"{f.name} must be one of {_STR_CHOICES[f.name]}, got {value!r}")
        elif f.name in _INT_FIELDS:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{f.name} must be an integer, got {value!r}")
            if value < 0:
                raise ConfigError(f"{f.name} must be >= 0, got {value}")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"{f.name} must be a finite number, got {value}")
            if f.name in _POSITIVE and value <= 0:
                raise ConfigError(f"{f.name} must be > 0, got {value}")
    if cfg.n_commanders > 1:
        raise ConfigError(f"n_commanders must be 0 or 1, got {cfg.n_commanders}")
    if cfg.n_defenders < 1:
        raise ConfigError("the scene needs at least one defender: n_commanders + n_guardians >= 1")
    if cfg.n_attackers < 1:
        raise ConfigError(f"n_attackers must be >= 1, got {cfg.n_attackers}")
    if cfg.n_targets < 1:
        raise ConfigError(f"n_targets must be >= 1 (attackers need a target), got {cfg.n_targets}")
    if cfg.n_deceivers > cfg.max_deceivers:
        raise ConfigError(
            f"n_deceivers must be in [0, max_deceivers={cfg.max_deceivers}], got {cfg.n_deceivers}"
        )
    if cfg.episode_len < 1:
        raise ConfigError(f"episode_len must be >= 1, got {cfg.episode_len}")
    if not 0 <= cfg.damping < 1:
        raise ConfigError(f"damping must be in [0, 1), got {cfg.damping}")
