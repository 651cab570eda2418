"""What the defenders do in a run's test episodes (paper/headroom.md, part 4), from a replay.

``python -m replication study headroom behaviour`` measures every run of the study that data/
holds and writes ``data/headroom-behaviour.json`` (each run's measures beside its manifest's
sha256, the platform that replayed it, and the file's own sha256); REPORT reads that file, so a
reader on another numeric platform, where the replay cannot reproduce, still reads the measures.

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

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from replication import rundir, runfiles
from replication.env.world import BattlefieldEnv
from replication.experiments import Run
from replication.metrics import EpisodeStats, decompose_tr, frame_csv_bytes, gzip_bytes
from replication.numerics import platform_id
from replication.provenance import code_version, read_sealed, write_sealed
from replication.runfiles import BEHAVIOUR
from replication.seeding import seed_streams
from replication.studies.headroom import design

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
    cfg, policy = rundir.open_run(run_dir)  # checks config and policy against the manifest
    manifest = rundir.read_json(run_dir / runfiles.MANIFEST, "manifest")
    published = run_dir / runfiles.TEST_LOG
    if rundir.sha256_file(published) != manifest["outputs"][runfiles.TEST_LOG]["sha256"]:
        raise rundir.RunFileError(f"{published}: sha256 does not match the manifest (file changed or corrupt)")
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
        raise ReplayMismatch(f"{run_dir}: the replayed test episodes differ from {runfiles.TEST_LOG} (another numeric platform "
                             "or other code); its behaviour measures can be computed only where the run reproduces")
    tr = decompose_tr(pd.concat(reach, ignore_index=True))
    T, Ta = int(log["T"].sum()), int(log["Ta"].sum())
    return {"episodes": episodes, "near_target": near / steps,
            "contacts_attackers": 1000 * Ta / episodes, "contacts_deceivers": 1000 * (T - Ta) / episodes,
            "dist_attacker": dist_a / steps, "dist_deceiver": (dist_d / steps) if cfg.scenario.n_deceivers else None,
            "reach_share": tr["reach_share"], "dwell": tr["dwell"], "Tr_per_1000": tr["Tr_per_1000"]}


# ----------------------------------------------------------------- the study's file of measures
BEHAVIOUR_COMMAND = "python -m replication study headroom behaviour"


def read_file(path: Path) -> dict:
    """data/headroom-behaviour.json after checking its own sha256 (ValueError otherwise)."""

    return read_sealed(path, BEHAVIOUR_COMMAND)


def source_digest(run_dir: Path) -> str:
    """The sha256 of a run's manifest: what the measures were computed from."""
    return rundir.sha256_file(Path(run_dir) / runfiles.MANIFEST)


def update(data_dir: Path, progress: bool = True) -> dict:
    """Measure every run of the study that data/ holds and the file lacks (or holds for another copy of
    the run), and write data/headroom-behaviour.json. Entries keyed by run folder, each with its
    source manifest's sha256; the platform and code version that replayed them are recorded."""
    from tqdm import tqdm


    data_dir = Path(data_dir)
    path = data_dir / BEHAVIOUR
    record = read_file(path) if path.exists() else {"runs": {}}
    folders = []
    for name, *_ in design.experiments():
        for seed in design.STUDY_SEEDS:

            folder = Run(name, seed).folder
            if rundir.is_tested(data_dir / folder):
                folders.append(folder)
    here = platform_id()
    todo, elsewhere = [], {}
    for f in folders:
        if record["runs"].get(f, {}).get("source") == source_digest(data_dir / f):
            continue
        made = platform_id(json.loads((data_dir / f / runfiles.MANIFEST).read_text())["numeric_platform"])
        if made == here:
            todo.append(f)
        else:  # the replay could not reproduce the run here: it waits for a machine of its platform
            elsewhere[f] = made
    record["not_replayed"] = dict(sorted({**{k: v for k, v in record.get("not_replayed", {}).items()
                                               if k not in record["runs"]}, **elsewhere}.items()))
    for folder in tqdm(todo, desc="behaviour", unit="run", disable=not progress):
        record["runs"][folder] = {"source": source_digest(data_dir / folder), **measures(data_dir / folder),
                                  "replayed_on": platform_id(), "code_version": code_version()}
    record["runs"] = dict(sorted(record["runs"].items()))
    record["not_replayed"] = {k: v for k, v in record["not_replayed"].items() if k not in record["runs"]}
    record["command"] = BEHAVIOUR_COMMAND
    record["what"] = "paper/headroom.md, part 4: what the defenders do in each run's test episodes (replayed)"
    return write_sealed(path, record)


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog=BEHAVIOUR_COMMAND,
                                 description="measure what the defenders do in the headroom study's runs (part 4)")
    ap.add_argument("--data", default="data")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        rec = update(Path(args.data), progress=not args.no_progress)
    except (ReplayMismatch, rundir.RunFileError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{Path(args.data) / BEHAVIOUR}: {len(rec['runs'])} runs measured; {len(rec['not_replayed'])} made on "
          "another numeric platform wait for a machine of theirs (listed under not_replayed)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
