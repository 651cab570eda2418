"""The fault panel of the reproduction check (paper/aggregation.md, amendment of 2026-12-21): each
fault a monkeypatch that breaks one thing a correct implementation does, and the verdicts of the
quick check on the fault runs in data/power/ (``power_rows``, ``caught_line``).

A fault is installed by ``Fault.apply(set_attr=setattr)`` in a process of its own (tests pass
pytest's monkeypatch.setattr); no file of the package is edited. Training and tables are
``replication.bench.power``'s.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

FAULT_SEEDS = (300, 301, 302, 303)
EPISODES = 10_000
TEST_EPISODES = 1_000
SHUFFLE_SEED = 20261221
"""Seed of the fault "shuffled" (its permutations come from a stream of its own)."""


# ----------------------------------------------------------------- the faults
def _no_learning(set_attr=setattr) -> None:
    from replication import maddpg

    init = maddpg.MADDPG.__init__

    def patched(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.cfg = dataclasses.replace(self.cfg, lr=self.cfg.lr * 0.0)

    set_attr(maddpg.MADDPG, "__init__", patched)


def _gamma_half(set_attr=setattr) -> None:
    from replication import maddpg

    init = maddpg.MADDPG.__init__

    def patched(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.cfg = dataclasses.replace(self.cfg, gamma=0.5)

    set_attr(maddpg.MADDPG, "__init__", patched)


def _ddpg(set_attr=setattr) -> None:
    """Each critic's inputs from the other agents (their observations and actions) are zero, in its
    forward pass and in its weight gradients: a critic Q_i(o_i, a_i), as DDPG's."""
    import torch

    from replication import maddpg

    def own(x: torch.Tensor) -> torch.Tensor:  # (N, B, N * W): keep block i of row i
        n, w = x.shape[0], x.shape[2] // x.shape[0]
        mask = torch.eye(n, dtype=x.dtype).repeat_interleave(w, dim=1).unsqueeze(1)  # (N, 1, N * W)
        return x * mask

    fwd, grads = maddpg.critic_forward, maddpg.critic_param_grads
    set_attr(maddpg, "critic_forward", lambda p, xo, xa, *a, **k: fwd(p, own(xo), own(xa), *a, **k))
    set_attr(maddpg, "critic_param_grads", lambda p, xo, xa, *a, **k: grads(p, own(xo), own(xa), *a, **k))


def _wrap_evaluate(change: Callable[[object, dict], None], set_attr=setattr) -> None:
    """Wrap replication.env.rewards.evaluate (the world calls it through the module) so that
    ``change(env, info)`` edits its result."""
    from replication.env import rewards

    evaluate = rewards.evaluate

    def patched(env, geom=None):
        info = evaluate(env, geom)
        change(env, info)
        return info

    set_attr(rewards, "evaluate", patched)


def _drop_terms(names: tuple[str, ...]) -> Callable[[object, dict], None]:
    def change(env, info):
        for name in names:
            term = info["terms"].get(name)
            if term is not None:
                info["reward"] = info["reward"] - term
                info["terms"][name] = term * 0.0
    return change


def _no_target_reward(set_attr=setattr) -> None:
    _wrap_evaluate(_drop_terms(("attacker/target_reached",)), set_attr)


def _no_deceiver_reward(set_attr=setattr) -> None:
    _wrap_evaluate(_drop_terms(("deceiver/intercepted", "deceiver/gauss_quadratic", "deceiver/attacker_distance")), set_attr)


def _target_radius_doubled(set_attr=setattr) -> None:
    """The attacker-target contact distance (attacker or defender size + target size) doubled in the
    rewards and counts; the bodies' sizes in the physics are unchanged."""
    from replication.env import rewards

    evaluate = rewards.evaluate

    def patched(env, geom=None):
        c = env.cfg
        reach = (c.attacker_size if c.target_contact == "attacker" else c.defender_size)
        env.cfg = dataclasses.replace(c, target_size=2 * (reach + c.target_size) - reach)
        try:
            return evaluate(env, geom)
        finally:
            env.cfg = c

    set_attr(rewards, "evaluate", patched)


def _shuffled(set_attr=setattr) -> None:
    """In every observation, the other agents' relative positions (the block other_rel_pos) come
    in a new random order of agents at every step, per world and agent."""
    import numpy as np

    from replication.env import world

    observe = world.BattlefieldEnv.observe
    rng = np.random.default_rng(SHUFFLE_SEED)

    def patched(self, geom=None):
        obs = observe(self, geom)
        E, N = obs.shape[:2]
        start = 4 + 2 * self.cfg.n_landmarks
        block = obs[:, :, start:start + 2 * (N - 1)].reshape(E, N, N - 1, 2)
        order = np.argsort(rng.random((E, N, N - 1)), axis=2)
        obs[:, :, start:start + 2 * (N - 1)] = np.take_along_axis(block, order[..., None], axis=2).reshape(E, N, -1)
        return obs

    set_attr(world.BattlefieldEnv, "observe", patched)


@dataclass(frozen=True)
class Fault:
    name: str
    description: str
    apply: Callable[..., None]
    """apply(set_attr=setattr): install the fault (tests pass pytest's monkeypatch.setattr)."""
    experiments: tuple[str, ...]


PANEL = {f.name: f for f in [
    Fault("no-learning", "no learning: every Adam step size times 0", _no_learning, ("sweep-nd0", "main")),
    Fault("ddpg", "critics that see only their own agent's observation and action (DDPG)", _ddpg, ("sweep-nd0", "main")),
    Fault("no-target-reward", "the attackers' target reward (c' term) switched off", _no_target_reward, ("sweep-nd0", "main")),
    Fault("gamma-0.5", "discount factor 0.5 in place of 0.95", _gamma_half, ("sweep-nd0", "main")),
    Fault("target-radius-x2", "the target contact radius doubled", _target_radius_doubled, ("sweep-nd0", "main")),
    Fault("no-deceiver-reward", "the deceivers' reward switched off", _no_deceiver_reward, ("main",)),
    Fault("shuffled", "the other agents' entries in every observation shuffled", _shuffled, ("sweep-nd0", "main")),
]}
"""The panel, in the order paper/aggregation.md lists it; the first four are required to be caught."""
REQUIRED = ("no-learning", "ddpg", "no-target-reward", "gamma-0.5")


def run_id(fault: str, experiment: str, seed: int) -> str:
    from replication.runfiles import FAULTS

    return f"{FAULTS}/{fault}/{experiment}-s{seed}"


def command(fault: str, experiment: str, seed: int) -> list[str]:
    return ["python", "-m", "replication.bench", "power", "train", fault, experiment, str(seed)]


# ----------------------------------------------------------------- judging
def curves(folders: list[Path], view=None) -> list[dict[str, float]]:
    """The curve statistics of each run folder's quick length, each verified first (read through
    ``view``, a replication.dataview.DataView, where given)."""
    from replication.references import curve_of, verified

    return [curve_of(verified(d, view), EPISODES, view) for d in folders]


def ensemble_curves(experiment: str, data) -> dict[str, list[dict[str, float]]]:
    """Platform -> the curve statistics of the runs of the reference ensemble of the paper's
    ``experiment`` (at the archive's constants); ``data``: a data folder or a DataView."""
    from replication.dataview import view_of
    from replication.experiments import ENSEMBLE_OF
    from replication.references import ensemble_runs

    view = view_of(data)
    return {p: curves([d for _, d in runs], view) for p, runs in ensemble_runs(ENSEMBLE_OF[experiment], view).items()}


@dataclass(frozen=True)
class PowerRow:
    fault: str
    experiment: str
    seeds: tuple[int, ...]
    flagged: tuple[bool, ...]
    by: tuple[str, ...]
    """The statistic that gave each seed its score."""
    scores: tuple[float, ...]
    threshold: float


def power_rows(data) -> list[PowerRow]:
    """Each fault and experiment with fault runs in ``data`` (a data folder or a DataView), judged
    against that experiment's ensemble as replication.reproduce would."""
    from replication import rundir
    from replication.dataview import view_of
    from replication.ensemble import judge_ensembles

    view = view_of(data)
    rows, refs = [], {}
    for f in PANEL.values():
        for e in f.experiments:
            done = [(s, view.dir / run_id(f.name, e, s)) for s in FAULT_SEEDS]
            done = [(s, d) for s, d in done if rundir.is_finished(d)]
            if not done:
                continue
            if e not in refs:
                refs[e] = ensemble_curves(e, view)
            if not any(len(v) >= 2 for v in refs[e].values()):
                continue
            flags, by, scores, th = [], [], [], math.nan
            for (s, d), y in zip(done, curves([d for _, d in done], view)):
                j = judge_ensembles(y, refs[e])
                worst = min(j.against, key=lambda a: a[2].value - a[3].value)  # the reference it is nearest to passing
                flags.append(not j.agrees)
                by.append(worst[2].statistic)
                scores.append(worst[2].value)
                th = worst[3].value
            rows.append(PowerRow(f.name, e, tuple(s for s, _ in done), tuple(flags), tuple(by), tuple(scores), th))
    return rows


def caught_line(cfg, data_dir: Path, n: int) -> str | None:
    """For ``reproduce``: which faults of the panel a quick check of this experiment caught, or None."""
    from replication.experiments import ENSEMBLE_OF
    from replication.references import ensemble_of

    if n != EPISODES:
        return None
    name = ensemble_of(cfg)
    base = {v: k for k, v in ENSEMBLE_OF.items()}.get(name)
    if base is None:
        return None
    try:
        rows = [r for r in power_rows(data_dir) if r.experiment == base]
    except Exception as err:  # noqa: BLE001 - the line is advice; the verdict does not depend on it
        return f"power panel: not read ({err})"
    if not rows:
        return None
    parts = [f"{r.fault} {sum(r.flagged)}/{len(r.flagged)}" for r in rows]
    return (f"faults this check caught at {EPISODES:,} episodes ({base}, seeds flagged; data/power, "
            f"python -m replication.bench power tables): " + ", ".join(parts))
