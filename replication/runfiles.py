"""The names of the files in a run folder and in a data folder: the one place they are written.

Standard library only, so a module that reads published runs (the report, the figures, the
studies' readers) names their files without importing torch. ``replication.rundir`` writes and
checks these files and re-exports every name here.

A run folder holds, while training:
    config.json               the full RunConfig
    episodes.partial.csv      per-episode log, appended after every batch of parallel episodes
    progress.json             episodes done so far (for `replicate`'s progress bar)
    checkpoint/               the last checkpoint (model + optimizer, RNG states, counters, log
                              length, the list of replay row files); written as checkpoint.tmp/
                              and renamed
    replay/                   the replay buffer's rows, one set of files per checkpoint's new rows
    .lock                     the pid of the one process writing the folder (an flock is held on it)
and when finished:
    episodes.csv.gz           the per-episode log (columns: replication.metrics)
    policy.safetensors        the final actors (``replication.load_policy``)
    test_episodes.csv.gz      the test episodes' log, and test_stats.json their statistics
    test_reach.csv.gz         per test episode: Tr and the first step an attacker reaches a target
    test_trajectories.json    positions of the rendered test episodes (the figures draw these)
    manifest.json             provenance and sha256 of every output; written last
A published run (data/) may hold blocks.csv.gz, the log in blocks of 100 episodes, instead of
episodes.csv.gz (replication.metrics.blocks); its manifest then records the full log's sha256.

A data folder holds run folders, index.json (``INDEX``) and certified.json (``CERTIFIED``).
Runs under ``FAULTS``/ were trained with a fault injected on purpose (replication.bench.power):
their configuration is an honest experiment's, so whatever compares runs by configuration (the
seeds of a run, runs that trained the same episodes) leaves them out.
"""

from __future__ import annotations

CONFIG, PARTIAL_LOG, LOG, POLICY, MANIFEST = "config.json", "episodes.partial.csv", "episodes.csv.gz", "policy.safetensors", "manifest.json"
TEST_LOG, TEST_STATS, BLOCKS = "test_episodes.csv.gz", "test_stats.json", "blocks.csv.gz"
TEST_REACH, TRAJECTORIES = "test_reach.csv.gz", "test_trajectories.json"
TEST_EXTRAS = (TEST_REACH, TRAJECTORIES)
"""Test-phase outputs beside the test log: per test episode the first step at which an attacker
reaches a target, and the positions of the rendered episodes (replication.evaluate)."""
CKPT, CKPT_TMP, CKPT_OLD = "checkpoint", "checkpoint.tmp", "checkpoint.old"
PROGRESS, LOCK = "progress.json", ".lock"
FAULTS = "power"
"""The data folder's subfolder of fault runs (the reproduction check's power panel)."""
REPLAY = "replay"
"""Folder of the replay buffer's row files, shared by successive checkpoints."""
WORK_FILES = (PARTIAL_LOG, PROGRESS, LOCK)
"""Files of an unfinished run that are never outputs."""
PUBLISHED = {"full": (CONFIG, LOG, POLICY, TEST_LOG, TEST_STATS, *TEST_EXTRAS, MANIFEST),
             "blocks": (CONFIG, BLOCKS, POLICY, TEST_LOG, TEST_STATS, *TEST_EXTRAS, MANIFEST)}
"""The files of a published run, by how its training log is kept."""

INDEX = "index.json"
"""The data folder's index: run id -> sha256 of its manifest.json (``replication.store.verify``
checks both). It also marks a data folder: everything under it is read-only."""
CERTIFIED = "certified.json"
"""The data folder's behavioural fingerprints and certified code versions (replication.fingerprint)."""
MUTATION_PANEL = "mutants.json"
"""The mutation panel of certification (replication.bench.mutants), with its own sha256."""
BEHAVIOUR = "headroom-behaviour.json"
"""The headroom study's behaviour measures of its runs (replication.studies.headroom.behaviour), with
their source runs' digests and its own sha256."""
TOP_FILES = (INDEX, CERTIFIED, MUTATION_PANEL, BEHAVIOUR)
"""The files a data folder itself holds besides run folders."""
