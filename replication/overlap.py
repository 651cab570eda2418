"""Runs in data/ that trained the same episodes, and whether they agree byte for byte.

Two published runs overlap when their configurations differ only in the experiment's name and the
number of training episodes. Training does not look ahead to the run's length, so at the same seed
the shorter run's training log must be, row for row, the first rows of the longer run's: a screen
run of the sensitivity study (25,000 episodes) is the start of the full-length run at its point,
and main (81,000) is the start of long (121,000). Runs of equal length must also end with the same
policy. Such pairs were often trained on other machines, by other commits of the code, at other
times; their agreement is the archive's evidence that its runs can be made again. That holds on
one numeric platform (replication.numerics): a pair made on two platforms is listed with its first
difference, and is expected to drift apart once learning starts.

The comparison is made at the finest level both runs keep: the per-episode log (episodes.csv.gz,
its text lines) where both have one, else the log in blocks of 100 episodes (blocks.csv.gz, or the
blocks that ``replication.metrics.blocks`` makes of a per-episode log, exactly as a published
run's blocks are made), over the shorter run's whole blocks.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pandas as pd

from replication.dataview import DataView, view_of
from replication.metrics import BLOCK, blocks, frame_csv_bytes
from replication.numerics import platform_id
from replication.runfiles import BLOCKS, FAULTS, LOG, POLICY

__all__ = ["compare", "must_agree", "overlap_sentence", "overlap_table", "training_key"]

COLUMNS = ["shorter", "longer", "level", "compared", "identical", "first difference", "counts differ from", "first update",
           "policy", "CPU model", "numeric platform", "commit"]
COUNTS = (b"T", b"Ta", b"Tr")
"""The log's count columns (steps in contact), which agree exactly wherever the episodes agree."""


def training_key(config: dict) -> str:
    """A run's config.json without the experiment's name and the episode count, as canonical JSON:
    runs with the same key (seed included) train the same episodes."""
    return json.dumps({k: v for k, v in config.items() if k not in ("experiment", "episodes")}, sort_keys=True)


def _episode_lines(view: DataView, run: str) -> list[bytes]:
    """The per-episode log's lines, header first."""
    return gzip.decompress(view.raw(run, LOG)).splitlines()


def _block_lines(view: DataView, run: str) -> list[bytes]:
    """The log in blocks of ``BLOCK`` episodes as CSV lines, header first."""
    if BLOCKS in view.outputs(run):
        return gzip.decompress(view.raw(run, BLOCKS)).splitlines()
    return frame_csv_bytes(blocks(view.csv(run, LOG))).splitlines()


def compare(data, shorter: str, longer: str) -> dict:
    """One row of ``overlap_table``: run ``shorter``'s training log against the start of run
    ``longer``'s (run ids, folders under ``data``: a data folder or a DataView)."""
    view = view_of(data)
    ms, ml = view.manifest(shorter), view.manifest(longer)
    n = ms["config"]["episodes"]
    if LOG in view.outputs(shorter) and LOG in view.outputs(longer):
        level, a, b, rows, unit = "episodes", _episode_lines(view, shorter), _episode_lines(view, longer), n, 1
    else:
        level, a, b, rows, unit = (f"{BLOCK}-episode blocks", _block_lines(view, shorter), _block_lines(view, longer),
                                   n // BLOCK, BLOCK)
    a, b = a[: rows + 1], b[: rows + 1]  # header and the shorter run's whole rows
    diff = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
    if diff is None and len(a) != len(b):
        diff = min(len(a), len(b))
    counts_diff = None if diff is None else _first_count_difference(a, b, max(diff, 1))
    same_length = n == ml["config"]["episodes"]
    policy = ""
    if same_length:
        policy = "same" if ms["outputs"][POLICY]["sha256"] == ml["outputs"][POLICY]["sha256"] else "differs"
    return {
        "shorter": shorter, "longer": longer,
        "level": level, "compared": rows * unit, "identical": diff is None,
        # the first differing row as the first episode it covers (row 0 is the header)
        "first difference": "" if diff is None else ("header" if diff == 0 else f"episode {(diff - 1) * unit:,}"),
        "counts differ from": "" if counts_diff is None else f"episode {(counts_diff - 1) * unit:,}",
        # the episode in which the first MADDPG update comes (transitions are counted 25 per episode)
        "first update": f"episode {ms['config']['maddpg']['learning_starts'] // ms['config']['scenario']['episode_len']:,}",
        "policy": policy,
        "CPU model": "same" if ms["environment"]["cpu"] == ml["environment"]["cpu"] else "different",
        "numeric platform": "same" if platform_id(ms["numeric_platform"]) == platform_id(ml["numeric_platform"]) else "different",
        "commit": "same" if ms["git"]["commit"] == ml["git"]["commit"] else "different",
    }


def _first_count_difference(a: list[bytes], b: list[bytes], start: int) -> int | None:
    """The first row from ``start`` on (row 0 is the header) whose COUNTS fields differ, or None;
    rows before the first differing line are equal, so the scan starts there."""
    header = a[0].split(b",") if a else []
    if not all(c in header for c in COUNTS):
        return None
    cols = [header.index(c) for c in COUNTS]
    return next((i for i, (x, y) in enumerate(zip(a[start:], b[start:]), start)
                 if [x.split(b",")[k] for k in cols] != [y.split(b",")[k] for k in cols]), None)


def overlap_table(data_dir: str | Path) -> pd.DataFrame:
    """Every overlapping pair of the runs in data/index.json: each run of a group with the same
    training key against the group's longest run (ties: the first in the index).
    Columns ``COLUMNS``; ``compared`` counts episodes; ``policy`` is "same" or "differs" for runs of
    equal length, else empty; ``counts differ from``: the first episode whose T, Ta or Tr differ (empty
    where none does); ``first update``: the episode of the shorter run's first MADDPG update;
    ``CPU model``, ``numeric platform`` and ``commit`` say whether the two
    manifests' CPU model, numeric platform (``numerics.platform_id``) and git commit are the same."""
    view = view_of(data_dir)
    groups: dict[str, list[tuple[int, str]]] = {}
    for rid in view.index():
        if rid.split("/", 1)[0] == FAULTS:  # trained with a fault on purpose: not the experiment's episodes
            continue
        cfg = view.config(rid)
        groups.setdefault(training_key(cfg), []).append((cfg["episodes"], rid))
    rows = []
    for runs in groups.values():
        longest = max(runs, key=lambda r: r[0])[1]
        rows += [compare(view, rid, longest) for _, rid in sorted(runs) if rid != longest]
    return pd.DataFrame(rows, columns=COLUMNS).sort_values("shorter", ignore_index=True)


def must_agree(table: pd.DataFrame) -> pd.Series:
    """The pairs that must agree byte for byte: those made on one numeric platform."""
    return table["numeric platform"] == "same"


def overlap_sentence(table: pd.DataFrame) -> str:
    """The table in one sentence (two where some pairs were made on two numeric platforms)."""
    if table.empty:
        return "data/ holds no two runs that trained the same episodes."
    same, across = table[must_agree(table)], table[~must_agree(table)]
    bad = same[~same["identical"] | (same["policy"] == "differs")]
    where = (f"; {(same['CPU model'] == 'different').sum()} of them between runs on different CPU models and "
             f"{(same['commit'] == 'different').sum()} between different commits of the code")
    if same.empty:
        out = "No pair was made on one numeric platform."
    elif bad.empty:
        out = f"{len(same)} of {len(same)} pairs made on one numeric platform agree byte for byte over {same['compared'].sum():,} episodes in all" + where + "."  # noqa: E501
    else:
        out = (f"{len(bad)} of {len(same)} pairs made on one numeric platform differ: "
               + ", ".join(f"{r.shorter} against {r.longer}" for r in bad.itertuples()) + where + ".")
    if not across.empty:
        split = across[~across["identical"]]
        drift = across[across["counts differ from"] != ""]
        out += (f" {len(across)} pairs were made on two numeric platforms, where only the counts of the episodes before "
                f"the first update (at {_episodes(across['first update'])}) are expected to agree, and their returns to "
                f"about the log's last digit: {len(across) - len(split)} agree byte for byte"
                + (f"; the logs of {len(split)} first differ at " + _episodes(split["first difference"]) if len(split) else "")
                + (", and their counts at " + _episodes(drift["counts differ from"]) if len(drift) else "")
                + ".")
    return out


def _episodes(cells: pd.Series) -> str:
    """Distinct "episode N" cells, in order, as one phrase."""
    return ", ".join(sorted(set(cells), key=_episode_key))


def _episode_key(text: str) -> int:
    """Sort key of a "first difference" cell ("header" first, then by episode)."""
    return -1 if text == "header" else int(text.split()[-1].replace(",", ""))
