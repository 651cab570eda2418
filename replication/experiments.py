"""The experiment registry: the paper's runs as data, and the full configuration of a run.

A run is fully described by (experiment, seed, overrides). ``RunConfig`` gathers the scene
(``ScenarioConfig``), the algorithm (``MADDPGConfig``) and the run's own settings; ``--set
key=value`` overrides any field of the three by name (the names do not overlap).

| id | N_d | deceiver reward | episodes | paper |
|---|---|---|---|---|
| main | 3 | deception | 81,000 | Figs 2-6, Tables 1-2 row N_d = 3 |
| control | 3 | evade only | 81,000 | Figs 7-11 |
| long | 3 | deception | 121,000 | Figs 12-15 |
| sweep-nd0 ... sweep-nd4 | 0..4 | deception | 81,000 | Tables 1-2 (sweep-nd3 is the main run) |
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

from replication.env.config import ConfigError, ScenarioConfig, make_config
from replication.maddpg import MADDPGConfig


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    episodes: int
    scenario: dict = field(default_factory=dict)
    paper: str = ""
    same_as: str | None = None
    """Another experiment this one is identical to (sweep-nd3 is the main run)."""


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in [
        Experiment("main", "N_d = 3 deceivers with the deception reward (eq. 7)", 81_000, {}, "Figs 2-6; Tables 1-2, N_d = 3"),
        Experiment("control", "N_d = 3 deceivers that only evade (controlled experiment)", 81_000,
                   {"deceiver_reward": "evade"}, "Figs 7-11"),
        Experiment("long", "the main setting trained for 121,000 episodes", 121_000, {}, "Figs 12-15"),
        *[
            Experiment(f"sweep-nd{k}", f"N_d = {k} deceivers with the deception reward", 81_000,
                       {"n_deceivers": k}, f"Tables 1-2, N_d = {k}", same_as="main" if k == 3 else None)
            for k in range(5)
        ],
    ]
}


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


@dataclass(frozen=True)
class RunConfig:
    experiment: str
    seed: int
    episodes: int
    scenario: ScenarioConfig
    maddpg: MADDPGConfig
    run: RunSettings

    def to_dict(self) -> dict[str, Any]:
        return {
            "experiment": self.experiment,
            "seed": self.seed,
            "episodes": self.episodes,
            "scenario": dataclasses.asdict(self.scenario),
            "maddpg": dataclasses.asdict(self.maddpg),
            "run": dataclasses.asdict(self.run),
        }

    def digest(self) -> str:
        """sha256 of the canonical JSON of the whole configuration."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "RunConfig":
        return RunConfig(
            d["experiment"], int(d["seed"]), int(d["episodes"]), make_config(**d["scenario"]),
            MADDPGConfig(**d["maddpg"]), RunSettings(**d["run"]),
        )


def _fields(cls) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls)}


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


def resolve(name: str, seed: int = 0, episodes: int | None = None, overrides: dict[str, Any] | None = None) -> RunConfig:
    """The full configuration of experiment ``name`` with ``overrides`` (field name -> value).

    Override values may be strings (as from the command line); they are parsed to the field's type.
    """
    if name not in EXPERIMENTS:
        raise ConfigError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")
    exp = EXPERIMENTS[name]
    if episodes is not None and episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {episodes}")
    groups = {"scenario": dict(exp.scenario), "maddpg": {}, "run": {}}
    defaults = {
        "scenario": make_config(**exp.scenario),
        "maddpg": MADDPGConfig(),
        "run": RunSettings(),
    }
    owners = {}
    for group, obj in defaults.items():
        for key in _fields(type(obj)):
            owners[key] = group
    for key, value in (overrides or {}).items():
        if key not in owners:
            raise ConfigError(f"unknown --set key {key!r}; allowed keys: {', '.join(sorted(owners))}")
        group = owners[key]
        if isinstance(value, str):
            value = parse_value(key, value, getattr(defaults[group], key))
        groups[group][key] = value
    try:
        maddpg = MADDPGConfig(**groups["maddpg"])
    except ValueError as err:
        raise ConfigError(str(err)) from None
    run = RunSettings(**groups["run"])
    if run.n_worlds < 1 or run.checkpoint_every < 1 or run.test_episodes < 0:
        raise ConfigError("n_worlds and checkpoint_every must be >= 1, test_episodes >= 0")
    for f in dataclasses.fields(maddpg):
        value = getattr(maddpg, f.name)
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{f.name} must be a finite number, got {value}")
    for key in ("lr", "gamma", "tau", "batch_size", "buffer_size", "hidden", "update_every"):
        if not getattr(maddpg, key) > 0:
            raise ConfigError(f"{key} must be > 0, got {getattr(maddpg, key)}")
    return RunConfig(name, int(seed), int(episodes or exp.episodes), make_config(**groups["scenario"]), maddpg, run)
