"""Runs that trained the same episodes agree byte for byte (replication/overlap.py)."""

import gzip
import hashlib
import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from replication.dataview import DataError
from replication.metrics import blocks, frame_csv_bytes, gzip_bytes
from replication.overlap import must_agree, overlap_sentence, overlap_table, training_key
from replication.runfiles import BLOCKS, LOG

DATA = Path(__file__).resolve().parents[1] / "data"


def test_training_key_ignores_only_the_name_and_the_length():
    cfg = {"experiment": "main", "episodes": 81_000, "seed": 0, "scenario": {"b": -1.0}, "run": {"n_worlds": 100}}
    assert training_key(cfg) == training_key({**cfg, "experiment": "long", "episodes": 121_000})
    assert training_key(cfg) != training_key({**cfg, "scenario": {"b": -0.3}})
    assert training_key(cfg) != training_key({**cfg, "run": {"n_worlds": 50}})


def _copy(quick_data: Path, dest: Path, runs=("main", "long")) -> Path:
    for r in runs:
        shutil.copytree(quick_data / r, dest / r)
    index = json.loads((quick_data / "index.json").read_text())
    (dest / "index.json").write_text(json.dumps({r: index[r] for r in runs}))
    return dest


def _reseal(run: Path, written: str, removed: str | None = None) -> None:
    """Record a rewritten file's digest in its run's manifest, as a run that logged those bytes would
    (``removed``: a file the run no longer publishes)."""
    m = json.loads((run / "manifest.json").read_text())
    m["outputs"][written] = {**m["outputs"].get(written, {}), "sha256": hashlib.sha256((run / written).read_bytes()).hexdigest()}
    if removed:
        del m["outputs"][removed]
    (run / "manifest.json").write_text(json.dumps(m))


def test_the_quick_long_run_begins_as_the_quick_main_run(quick_data, tmp_path):
    t = overlap_table(_copy(quick_data, tmp_path))
    assert t[["shorter", "longer", "level", "compared", "identical"]].values.tolist() == [["main", "long", "episodes", 300, True]]
    assert overlap_sentence(t).startswith("1 of 1 pairs made on one numeric platform agree byte for byte over 300 episodes")


def test_a_changed_episode_is_found_at_its_episode(quick_data, tmp_path):
    data = _copy(quick_data, tmp_path)
    log = pd.read_csv(data / "long" / LOG)
    log.loc[log["episode"] == 123, "Tr"] += 1
    (data / "long" / LOG).write_bytes(gzip_bytes(frame_csv_bytes(log)))
    with pytest.raises(DataError, match="long/episodes.csv.gz: sha256 does not match"):  # an edited copy is not read
        overlap_table(data)
    _reseal(data / "long", LOG)
    row = overlap_table(data).iloc[0]
    assert not row["identical"] and row["first difference"] == "episode 123" and row["counts differ from"] == "episode 123"
    assert overlap_sentence(overlap_table(data)).startswith("1 of 1 pairs made on one numeric platform differ: main against long")


def test_a_run_kept_in_blocks_is_compared_block_by_block(quick_data, tmp_path):
    data = _copy(quick_data, tmp_path)
    full = pd.read_csv(data / "main" / LOG)
    (data / "main" / BLOCKS).write_bytes(gzip_bytes(frame_csv_bytes(blocks(full))))
    (data / "main" / LOG).unlink()
    _reseal(data / "main", BLOCKS, removed=LOG)
    row = overlap_table(data).iloc[0]
    assert row["level"] == "100-episode blocks" and row["compared"] == 300 and row["identical"]
    b = pd.read_csv(data / "main" / BLOCKS)
    b.loc[2, "return/attacker_0"] += 0.5  # the block of episodes 200-299
    (data / "main" / BLOCKS).write_bytes(gzip.compress(frame_csv_bytes(b)))
    _reseal(data / "main", BLOCKS)
    row = overlap_table(data).iloc[0]
    assert not row["identical"] and row["first difference"] == "episode 200"


def test_a_pair_made_on_two_numeric_platforms_need_not_agree(quick_data, tmp_path):
    data = _copy(quick_data, tmp_path)
    log = pd.read_csv(data / "long" / LOG)
    log.loc[log["episode"] == 150, "Tr"] += 1  # as if the other platform's rounding had drifted from episode 150
    (data / "long" / LOG).write_bytes(gzip_bytes(frame_csv_bytes(log)))
    _reseal(data / "long", LOG)
    m = json.loads((data / "long" / "manifest.json").read_text())
    m["numeric_platform"] = {**m["numeric_platform"], "arch": "aarch64", "cpu_vendor": "0x41", "torch_cpu_capability": "SVE256"}
    (data / "long" / "manifest.json").write_text(json.dumps(m))
    t = overlap_table(data)
    assert t.iloc[0]["numeric platform"] == "different" and not must_agree(t).any()
    assert t.iloc[0]["counts differ from"] == "episode 150" and t.iloc[0]["first update"] == "episode 100"
    assert overlap_sentence(t) == ("No pair was made on one numeric platform. 1 pairs were made on two numeric platforms, "
                                   "where only the counts of the episodes before the first update (at episode 100) are "
                                   "expected to agree, and their returns to about the log's last digit: 0 agree byte for "
                                   "byte; the logs of 1 first differ at episode 150, and their counts at episode 150.")


def test_runs_without_a_partner_make_no_pairs(quick_data, tmp_path):
    t = overlap_table(_copy(quick_data, tmp_path, runs=("main", "control")))
    assert t.empty and overlap_sentence(t) == "data/ holds no two runs that trained the same episodes."


def test_every_pair_of_published_runs_that_trained_the_same_episodes_agrees():
    """Across machines and commits: e.g. the first 81,000 episodes of long are main's, and each
    screen run of the sensitivity study is the start of the full-length run at its point."""
    if not (DATA / "index.json").exists():
        pytest.skip("no published data/")
    t = overlap_table(DATA)
    if t.empty:
        pytest.skip("data/ holds no overlapping runs")
    t = t[must_agree(t)]
    assert not t.empty
    assert t["identical"].all(), t[~t["identical"]].to_string()
    assert (t["policy"] != "differs").all(), t[t["policy"] == "differs"].to_string()
