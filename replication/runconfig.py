"""The full configuration of one run: scene, algorithm and run settings, each validating itself.

``RunConfig`` gathers a ``ScenarioConfig`` (replication.env.config), a ``MADDPGConfig``
(replication.maddpg) and ``RunSettings``. Every constructor checks its own fields, so a config made
from the command line, from a config.json or in Python is checked the same way, before anything is
written. The experiment registry (replication.experiments) builds these from experiment names.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

from replication.env.config import ConfigError, ScenarioConfig, make_config
from replication.maddpg import MADDPGConfig

GROUPS = ("scenario", "maddpg", "run")


def json_bytes(obj: Any) -> bytes:
    """The project's JSON form of ``obj`` as bytes: keys sorted, two-space indent, a final newline
    (config.json, test_stats.json, test_trajectories.json, and every other JSON file it writes)."""
    return (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode()


@dataclass(frozen=True)
class RunSettings:
    """Settings of a training run that are neither scene nor algorithm."""

    n_worlds: int = 100
    """Parallel worlds stepped together (episodes of one batch start together). Our choice: 100
    makes one update round per vector step at update_every = 100."""
    checkpoint_every: int = 10_000
    """Episodes between checkpoints (rounded to whole batches of n_worlds)."""
    test_episodes: int = 1_000
    """Noise-free test episodes after training (paper Table 2)."""

    def __post_init__(self) -> None:
        for key in ("n_worlds", "checkpoint_every", "test_episodes"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{key} must be an integer, got {value!r}")
        if self.n_worlds < 1 or self.checkpoint_every < 1:
            raise ConfigError(f"n_worlds and checkpoint_every must be >= 1, got {self.n_worlds} and {self.checkpoint_every}")
        if self.test_episodes < 0:
            raise ConfigError(f"test_episodes must be >= 0, got {self.test_episodes}")


def check_maddpg(m: MADDPGConfig) -> None:
    """Ranges of the algorithm's settings (raises ConfigError naming the field)."""
    for f in dataclasses.fields(m):
        value = getattr(m, f.name)
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{f.name} must be a finite number, got {value}")
    for key in ("lr", "batch_size", "buffer_size", "hidden", "update_every", "adam_eps"):
        if not getattr(m, key) > 0:
            raise ConfigError(f"{key} must be > 0, got {getattr(m, key)}")
    for key in ("gamma", "tau"):
        if not 0 < getattr(m, key) <= 1:
            raise ConfigError(f"{key} must be in (0, 1], got {getattr(m, key)}")
    if m.learning_starts < 0:
        raise ConfigError(f"learning_starts must be >= 0, got {m.learning_starts}")
    if m.buffer_size < max(m.batch_size, m.learning_starts):
        raise ConfigError(
            f"buffer_size ({m.buffer_size}) must be at least batch_size ({m.batch_size}) and learning_starts "
            f"({m.learning_starts}); a smaller buffer would never start learning"
        )


@dataclass(frozen=True)
class RunConfig:
    experiment: str
    seed: int
    episodes: int
    scenario: ScenarioConfig
    maddpg: MADDPGConfig
    run: RunSettings

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"--seed must be a non-negative integer, got {self.seed!r}")
        if isinstance(self.episodes, bool) or not isinstance(self.episodes, int) or self.episodes < 1:
            raise ConfigError(f"--episodes must be >= 1, got {self.episodes!r}")
        check_maddpg(self.maddpg)

    def config_bytes(self) -> bytes:
        """The bytes of a run's config.json."""
        return json_bytes(self.to_dict())

    def to_dict(self) -> dict[str, Any]:
        return {
            "experiment": self.experiment,
            "seed": self.seed,
            "episodes": self.episodes,
            "scenario": self.scenario.to_dict(),
            "maddpg": dataclasses.asdict(self.maddpg),
            "run": dataclasses.asdict(self.run),
        }

    def digest(self) -> str:
        """sha256 of the canonical JSON of the whole configuration."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "RunConfig":
        """Rebuild (and validate) a configuration from ``to_dict``'s form; ConfigError if malformed."""
        try:
            return RunConfig(
                d["experiment"], int(d["seed"]), int(d["episodes"]), make_config(**d["scenario"]),
                make_maddpg(**d["maddpg"]), RunSettings(**d["run"]),
            )
        except (KeyError, TypeError, AttributeError) as err:
            raise ConfigError(f"not a run configuration: {type(err).__name__}: {err}") from None


def make_maddpg(**kwargs: Any) -> MADDPGConfig:
    """MADDPGConfig with unknown keys and bad values reported as ConfigError."""
    names = {f.name for f in dataclasses.fields(MADDPGConfig)}
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise ConfigError(f"unknown MADDPG key(s) {unknown}; allowed keys: {', '.join(sorted(names))}")
    try:
        return MADDPGConfig(**kwargs)
    except ValueError as err:
        raise ConfigError(str(err)) from None


def field_owners() -> dict[str, str]:
    """``--set`` name -> the group that owns it; the three groups' field names never overlap."""
    owners: dict[str, str] = {}
    for group, cls in zip(GROUPS, (ScenarioConfig, MADDPGConfig, RunSettings)):
        for f in dataclasses.fields(cls):
            if f.name in owners:
                raise AssertionError(f"--set name {f.name!r} is a field of both {owners[f.name]} and {group}")
            owners[f.name] = group
    return owners


def parse_value(key: str, text: str, current: Any) -> Any:
    """Parse ``--set key=text`` into the type of the field's current value."""
    try:
        if isinstance(current, bool):
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return text.lower() in ("true", "1")
        if isinstance(current, int):
            return int(text.replace("_", ""))
        if isinstance(current, float):
            return float(text)
    except ValueError:
        raise ConfigError(f"--set {key}={text}: expected a {type(current).__name__}") from None
    return text
