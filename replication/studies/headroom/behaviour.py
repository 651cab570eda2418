"""What the defenders do in a run's test episodes (paper/headroom.md, part 4), from a replay.

``python -m replication study headroom behaviour`` measures every run of the study that data/
holds and writes ``data/headroom-behaviour.json`` (each run's measures beside its manifest's
sha256, the platform that replayed it, and the file's own sha256); REPORT reads that file, so a
reader on another numeric platform, where the replay cannot reproduce, still reads the measures.

Two kinds of measure. The *logged* ones come from the run's published per-episode files
(``test_episodes.csv.gz``, ``test_reach.csv.gz``, each checked against the manifest's sha256), so
every run has them wherever it is read:
- ``contacts_attackers``, ``contacts_deceivers``: defender contacts with attackers (Ta) and with
  deceivers (T - Ta), per 1,000 episodes;
- ``reach_share``, ``dwell``, ``Tr_per_1000``: replication.metrics.decompose_tr of the episodes.

The *replayed* ones need the positions, which no published file holds: the run's test episodes are
played again with its published policy from its own test stream, batch by batch as
``replication.rollout.play`` plays them, and the replayed per-episode log must equal the published
one byte for byte (else ``ReplayMismatch``: another numeric platform or other code), so they
describe the episodes the published numbers count. The run's own numeric platform reproduces
them; another may (paper/headroom.md, amendment of 2026-12-22 (d)): the byte check decides.
Means over the test episodes' defender-steps, in world units:
- ``near_target``: share of defender-steps within ``NEAR`` of a target's centre;
- ``dist_attacker``, ``dist_deceiver``: distance from a defender to its nearest attacker and to its
  nearest deceiver (None without deceivers).
"""

from __future__ import annotations

import io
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


REPLAYED = ("near_target", "dist_attacker", "dist_deceiver")
"""The measures that only a replay gives, where it reproduces the published test log."""


def logged_measures(run_dir: Path) -> dict:
    """The measures the run's published test files give (module docstring); RunFileError if a file
    fails its digest."""
    run_dir = Path(run_dir)
    manifest = rundir.read_json(run_dir / runfiles.MANIFEST, "manifest")
    log = pd.read_csv(io.BytesIO(rundir.published_bytes(run_dir, runfiles.TEST_LOG, manifest)), compression="gzip")
    reach = pd.read_csv(io.BytesIO(rundir.published_bytes(run_dir, runfiles.TEST_REACH, manifest)), compression="gzip")
    episodes = len(log)
    tr = decompose_tr(reach)
    T, Ta = int(log["T"].sum()), int(log["Ta"].sum())
    return {"episodes": episodes, "contacts_attackers": 1000 * Ta / episodes,
            "contacts_deceivers": 1000 * (T - Ta) / episodes,
            "reach_share": tr["reach_share"], "dwell": tr["dwell"], "Tr_per_1000": tr["Tr_per_1000"]}


def replayed_measures(run_dir: Path) -> dict:
    """The measures of REPLAYED, from a replay of the run's test episodes (module docstring);
    ReplayMismatch if the replay differs from the published test log, RunFileError if the run's
    files fail their digests."""
    run_dir = Path(run_dir)
    cfg, policy = rundir.open_run(run_dir)  # checks config and policy against the manifest
    manifest = rundir.read_json(run_dir / runfiles.MANIFEST, "manifest")
    published = rundir.published_bytes(run_dir, runfiles.TEST_LOG, manifest)
    episodes = manifest["test"]["episodes"]
    rng = np.random.default_rng(seed_streams(cfg.seed)["test"])
    parts = []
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
        done += E
    if gzip_bytes(frame_csv_bytes(pd.concat(parts, ignore_index=True))) != published:
        raise ReplayMismatch(f"{run_dir}: the replayed test episodes differ from {runfiles.TEST_LOG} (another numeric platform "
                             "or other code); its replayed measures can be computed only where the run reproduces")
    return {"near_target": near / steps, "dist_attacker": dist_a / steps,
            "dist_deceiver": (dist_d / steps) if cfg.scenario.n_deceivers else None}


def measures(run_dir: Path) -> dict:
    """Every part-4 measure of a tested run: the logged ones and the replayed ones."""
    return {**logged_measures(run_dir), **replayed_measures(run_dir)}


# ----------------------------------------------------------------- the study's file of measures
BEHAVIOUR_COMMAND = "python -m replication study headroom behaviour"


def read_file(path: Path) -> dict:
    """data/headroom-behaviour.json after checking its own sha256 (ValueError otherwise)."""

    return read_sealed(path, BEHAVIOUR_COMMAND)


def source_digest(run_dir: Path) -> str:
    """The sha256 of a run's manifest: what the measures were computed from."""
    return rundir.sha256_file(Path(run_dir) / runfiles.MANIFEST)


def study_folders(data_dir: Path) -> list[str]:
    """The run folders (relative to data/) of the study's tested runs that data/ holds."""
    return [folder for name, *_ in design.experiments() for seed in design.STUDY_SEEDS
            if rundir.is_tested(Path(data_dir) / (folder := Run(name, seed).folder))]


def unmeasured(record: dict, sources: dict[str, str]) -> list[str]:
    """The runs of ``sources`` (run folder -> sha256 of its manifest) that ``record`` (the file's
    content) lacks or holds for another copy."""
    return [f for f, digest in sources.items() if record.get("runs", {}).get(f, {}).get("source") != digest]


def update(data_dir: Path, progress: bool = True) -> dict:
    """Measure every run of the study that data/ holds and the file lacks (or holds for another copy of
    the run, or without the replayed measures), and write data/headroom-behaviour.json. Entries keyed
    by run folder, each with its source manifest's sha256 and the logged measures, and the replayed
    ones, with the platform and code version that replayed it, where the replay here gives the
    published test log byte for byte (paper/headroom.md, amendment of 2026-12-22 (d)). A replay that
    differs leaves a run made on another numeric platform in ``not_replayed`` (with the platform that
    made it and the one that tried), and is a ReplayMismatch for a run made on this one."""
    from tqdm import tqdm

    data_dir = Path(data_dir)
    path = data_dir / BEHAVIOUR
    record = read_file(path) if path.exists() else {"runs": {}}
    sources = {f: source_digest(data_dir / f) for f in study_folders(data_dir)}
    stale = set(unmeasured(record, sources))
    here = platform_id()
    todo = [f for f in sources if f in stale or REPLAYED[0] not in record["runs"][f]]
    elsewhere = {}
    for folder in tqdm(todo, desc="behaviour", unit="run", disable=not progress):
        made = platform_id(json.loads((data_dir / folder / runfiles.MANIFEST).read_text())["numeric_platform"])
        entry = {"source": sources[folder], **logged_measures(data_dir / folder)}
        try:
            entry.update(replayed_measures(data_dir / folder), replayed_on=here, code_version=code_version())
        except ReplayMismatch:
            if made == here:
                raise
            elsewhere[folder] = {"made_on": made, "tried_on": here}  # waits for a machine whose replay reproduces it
        record["runs"][folder] = entry
    record["runs"] = dict(sorted(record["runs"].items()))
    record["not_replayed"] = dict(sorted(elsewhere.items()))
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
    print(f"{Path(args.data) / BEHAVIOUR}: {len(rec['runs'])} runs measured; for {len(rec['not_replayed'])}, made on "
          "another numeric platform whose replay here differs, the replayed measures wait for a machine that reproduces "
          "them (listed under not_replayed)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
