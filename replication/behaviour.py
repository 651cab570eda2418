"""What the defenders do in a run's test episodes (paper/headroom.md, part 4), from a replay.

The run's test episodes are played again with its published policy from its own test stream,
batch by batch as ``replication.rollout.play`` plays them; the replayed per-episode log must equal
the published ``test_episodes.csv.gz`` byte for byte (else ``ReplayMismatch``: another numeric
platform or other code), so the measures describe the episodes the published numbers count.

Measures (means over the test episodes' defender-steps unless said otherwise; world units):
- ``near_target``: share of defender-steps within ``NEAR`` of a target's centre;
- ``contacts_attackers``, ``contacts_deceivers``: defender contacts with attackers (Ta) and with
  deceivers (T - Ta), per 1,000 episodes;
- ``dist_attacker``, ``dist_deceiver``: distance from a defender to its nearest attacker and to its
  nearest deceiver (None without deceivers);
- ``reach_share``, ``dwell``, ``Tr_per_1000``: replication.metrics.decompose_tr of the episodes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from replication import rundir as R
from replication.env.world import BattlefieldEnv
from replication.metrics import EpisodeStats, decompose_tr, frame_csv_bytes, gzip_bytes
from replication.seeding import seed_streams

NEAR = 0.3
"""Distance of a defender to a target's centre that counts as guarding it (paper/headroom.md)."""
TEST_BATCH = 100
"""Episodes per batch of the test phase (``rollout.play``'s default): each batch's start states are
drawn together from the test stream, so the replay must batch as it did."""


class ReplayMismatch(RuntimeError):
    """The replayed test episodes differ from the published test log."""


def measures(run_dir: Path) -> dict:
    """The part-4 measures of a tested run (module docstring); ReplayMismatch if the replay
    differs from the published test log, RunFileError if the run's files fail their digests."""
    run_dir = Path(run_dir)
    cfg, policy = R.open_run(run_dir)  # checks config and policy against the manifest
    manifest = R.read_json(run_dir / R.MANIFEST, "manifest")
    published = run_dir / R.TEST_LOG
    if R.sha256_file(published) != manifest["outputs"][R.TEST_LOG]["sha256"]:
        raise R.RunFileError(f"{published}: sha256 does not match the manifest (file changed or corrupt)")
    episodes = manifest["test"]["episodes"]
    rng = np.random.default_rng(seed_streams(cfg.seed)["test"])
    parts, reach = [], []
    near = dist_a = dist_d = steps = 0.0
    done = 0
    while done < episodes:
        E = min(TEST_BATCH, episodes - done)
        env = BattlefieldEnv(cfg.scenario, n_worlds=E, seed=None)
        obs = env.reset(rng=rng)
        stats = EpisodeStats(env, done)
        D, nA = env.n_def, env.n_att
        for _ in range(cfg.scenario.episode_len):
            obs, reward, info = env.step(policy.actions.command(policy.act_batch(obs)))
            stats.add(reward, info)
            dist = env.geometry().dist  # (E, N, N + L)
            to_targets = dist[:, :D, env.n_agents + env.sl_target.start: env.n_agents + env.sl_target.stop]
            near += float((to_targets.min(axis=2) < NEAR).sum())
            dist_a += float(dist[:, :D, D:D + nA].min(axis=2).sum())
            if env.n_dec:
                dist_d += float(dist[:, :D, D + nA:env.n_agents].min(axis=2).sum())
            steps += E * D
        parts.append(pd.DataFrame(stats.columns()))
        reach.append(pd.DataFrame(stats.reach()))
        done += E
    log = pd.concat(parts, ignore_index=True)
    if gzip_bytes(frame_csv_bytes(log)) != published.read_bytes():
        raise ReplayMismatch(f"{run_dir}: the replayed test episodes differ from {R.TEST_LOG} (another numeric platform "
                             "or other code); its behaviour measures can be computed only where the run reproduces")
    tr = decompose_tr(pd.concat(reach, ignore_index=True))
    T, Ta = int(log["T"].sum()), int(log["Ta"].sum())
    return {"episodes": episodes, "near_target": near / steps,
            "contacts_attackers": 1000 * Ta / episodes, "contacts_deceivers": 1000 * (T - Ta) / episodes,
            "dist_attacker": dist_a / steps, "dist_deceiver": (dist_d / steps) if cfg.scenario.n_deceivers else None,
            "reach_share": tr["reach_share"], "dwell": tr["dwell"], "Tr_per_1000": tr["Tr_per_1000"]}
