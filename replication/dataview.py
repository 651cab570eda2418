"""One read-only view of a data folder: each file read at most once, and checked before use.

``DataView(data_dir)`` hands out a published run's manifest, configuration, test statistics and
compact training log, by folder or by (experiment, seed). The first read of a run's file checks it
against the sha256 its manifest records (``DataError`` otherwise: a damaged or edited copy is never
used); later reads of the same file come from memory. ``reads`` counts the reads from disk per
path, so a caller can show that no file was read twice.

Frames are handed out as copies; dicts (manifests, configurations, test statistics) are the view's
own: treat them as read-only.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections import Counter
from pathlib import Path

import pandas as pd

from replication.counts import Counts, test_counts, window_counts
from replication.metrics import block_totals, blocks
from replication.provenance import read_sealed
from replication.runfiles import BLOCKS, CONFIG, LOG, MANIFEST, TEST_LOG, TEST_STATS


class DataError(ValueError):
    """A file of data/ that is missing from its manifest or differs from the digest it records."""


class DataView:
    def __init__(self, data_dir: Path):
        self.dir = Path(data_dir)
        self.reads: Counter[str] = Counter()
        self._raw: dict[Path, bytes] = {}
        self._parsed: dict[tuple[Path, str], object] = {}
        self._derived: dict[object, object] = {}
        self._verified: set[Path] = set()  # files whose bytes were checked against their manifest

    def derived(self, key, compute):
        """``compute()``, once per view: a value computed from this view's files that several
        readers ask for (``key``, hashable, names it: a study's loaded runs, its verdicts)."""
        if key not in self._derived:
            self._derived[key] = compute()
        return self._derived[key]

    # ------------------------------------------------------------------ files
    def _read(self, path: Path) -> bytes:
        if path not in self._raw:
            self.reads[str(path)] += 1
            self._raw[path] = path.read_bytes()
        return self._raw[path]

    def unchecked_bytes(self, path: Path) -> bytes:
        """A file's bytes, read once and not checked: for the files that hold the digests themselves
        (a manifest, index.json), which the caller checks against the digest one level up."""
        return self._read(Path(path))

    def manifest(self, folder: str | Path) -> dict | None:
        """The manifest of the run in ``folder`` (relative to the data folder), or None if there is none."""
        path = self.dir / folder / MANIFEST
        key = (path, "json")
        if key not in self._parsed:
            self._parsed[key] = json.loads(self._read(path)) if path.exists() else None
        return self._parsed[key]

    def raw(self, folder: str | Path, name: str) -> bytes:
        """A published file's bytes, checked against its manifest's sha256 (DataError otherwise)."""
        manifest = self.manifest(folder)
        path = self.dir / folder / name
        if manifest is None:
            raise DataError(f"{self.dir / folder}: holds no published run (no {MANIFEST})")
        want = (manifest.get("outputs") or {}).get(name, {}).get("sha256")
        if want is None:
            raise DataError(f"{path}: not among the outputs its manifest lists")
        data = self._read(path)
        if path not in self._verified:
            if hashlib.sha256(data).hexdigest() != want:
                raise DataError(f"{path}: sha256 does not match its manifest (a damaged or edited copy); restore it from git")
            self._verified.add(path)
        return data

    def problems(self, folder: str | Path) -> list[str]:
        """``replication.rundir.manifest_problems`` of the run in ``folder``, computed once, its files
        hashed from this view's reads (so a file checked here is not read from disk again)."""
        key = (self.dir / folder, "problems")
        if key not in self._parsed:
            from replication.rundir import manifest_problems

            self._parsed[key] = manifest_problems(self.dir / folder, read=self._read)
            if not self._parsed[key]:  # every output's bytes were just hashed and matched
                self._verified.update(self.dir / folder / name for name in (self.manifest(folder) or {}).get("outputs") or {})
        return self._parsed[key]

    def json(self, folder: str | Path, name: str):
        key = (self.dir / folder / name, "json")
        if key not in self._parsed:
            self._parsed[key] = json.loads(self.raw(folder, name))
        return self._parsed[key]

    def csv(self, folder: str | Path, name: str) -> pd.DataFrame:
        """A published CSV file (gzip-compressed if its name ends in .gz), parsed once; a copy each
        call, so no caller sees another's changes."""
        key = (self.dir / folder / name, "csv")
        if key not in self._parsed:
            compression = "gzip" if name.endswith(".gz") else None
            self._parsed[key] = pd.read_csv(io.BytesIO(self.raw(folder, name)), compression=compression)
        return self._parsed[key].copy()

    def outputs(self, folder: str | Path) -> dict:
        """The files a run's manifest lists (name -> {"sha256", ...}); {} without a manifest."""
        return (self.manifest(folder) or {}).get("outputs") or {}

    def index(self) -> dict:
        """The data folder's index.json (run id -> the sha256 of its manifest), or {}."""
        path = self.dir / "index.json"
        key = (path, "json")
        if key not in self._parsed:
            self._parsed[key] = json.loads(self._read(path)) if path.exists() else {}
        return self._parsed[key]

    def sealed(self, name: str, remake: str) -> dict | None:
        """A sealed JSON file at the data folder's top (replication.provenance.read_sealed), or None
        if there is none; DataError if its sha256 does not match."""

        path = self.dir / name
        key = (path, "sealed")
        if key not in self._parsed:
            if not path.exists():
                return None
            self.reads[str(path)] += 1
            try:
                self._parsed[key] = read_sealed(path, remake)
            except ValueError as err:
                raise DataError(str(err)) from None
        return self._parsed[key]

    # ------------------------------------------------------------------ runs
    def folder(self, experiment: str, seed: int) -> str:
        """Where the registry publishes ``experiment`` at ``seed`` (``Run.folder``)."""
        from replication.experiments import Run

        return Run(experiment, seed).folder

    def has(self, folder: str) -> bool:
        m = self.manifest(folder)
        return m is not None and TEST_STATS in (m.get("outputs") or {})

    def config(self, folder: str) -> dict:
        return self.json(folder, CONFIG)

    def test_stats(self, folder: str) -> dict:
        return self.json(folder, TEST_STATS)

    def compact_log(self, folder: str) -> pd.DataFrame:
        """The run's training log as 100-episode blocks (replication.metrics.blocks)."""
        key = (self.dir / folder, "blocks")
        if key not in self._parsed:
            self._parsed[key] = self.csv(folder, BLOCKS) if BLOCKS in self.outputs(folder) else blocks(self.csv(folder, LOG))
        return self._parsed[key].copy()

    def run(self, folder: str | Path) -> tuple[pd.DataFrame, dict, dict]:
        """(training log, test statistics, configuration) of the run in ``folder``, the log sorted by
        episode; FileNotFoundError, saying where it looked, if no run is published there.

        A run published with its full log gives one row per training episode. A run published with
        the compact log (blocks.csv.gz) gives one row per 100 episodes, as totals
        (``replication.metrics.block_totals``: column ``episode`` is the row's first episode, column
        ``episodes`` its length); sums over rows, ``n_episodes`` and ``episode_count`` of
        replication.plotting read both forms alike."""
        outputs = self.outputs(folder)
        if LOG in outputs:
            log = self.csv(folder, LOG)
        elif BLOCKS in outputs:
            log = block_totals(self.csv(folder, BLOCKS))
        else:
            where = (self.dir / folder).resolve()
            raise FileNotFoundError(f"{where} holds no run (no {LOG} or {BLOCKS} in a manifest)" + (
                "; a fresh clone has every run: is this the data folder you meant? (REPLICATION_DATA)"
                if where.parent.exists() else f"; {where.parent} does not exist: set REPLICATION_DATA to the data folder"))
        return log.sort_values("episode", ignore_index=True), self.test_stats(folder), self.config(folder)

    def test_log(self, folder: str | Path) -> pd.DataFrame:
        """The per-episode log of the run's noise-free test episodes."""
        return self.csv(folder, TEST_LOG)

    def full_run(self, experiment: str, seed: int) -> tuple[pd.DataFrame, int, str] | None:
        """(compact training log, episodes, folder) of the registry's ``experiment`` at ``seed``
        (replication.metrics.blocks: one row per 100 episodes), or None unless it is published at the
        experiment's full length (a reduced-length run is no part of a study)."""
        from replication.experiments import EXPERIMENTS

        folder = self.folder(experiment, seed)
        if not self.has(folder):
            return None
        episodes = self.config(folder)["episodes"]
        if episodes != EXPERIMENTS[experiment].episodes:
            return None
        return self.compact_log(folder), episodes, folder

    def counts(self, experiment: str, seed: int, window: int) -> tuple[Counts, Counts] | None:
        """(last ``window`` training episodes, test) counts per 1,000 episodes of the registry's
        ``experiment`` at ``seed`` (replication.counts), or None unless ``full_run`` finds it."""
        got = self.full_run(experiment, seed)
        if got is None:
            return None
        log, episodes, folder = got
        return window_counts(log, window, episodes), test_counts(self.test_stats(folder))


def view_for(folder: str | Path, view: "DataView | None" = None) -> tuple[DataView, str]:
    """(a view, the folder relative to it) for reading the run in ``folder``: ``view`` where the
    folder lies below its data folder, else a new view of the folder's parent."""
    folder = Path(folder)
    if view is not None:
        try:
            return view, folder.relative_to(view.dir).as_posix()
        except ValueError:
            pass
    return DataView(folder.parent), folder.name


def view_of(data: "str | Path | DataView") -> DataView:
    """``data`` if it is a view already, else a new view of the folder ``data`` (which then reads
    its files afresh): the readers below take either, so a report build hands one view to all."""
    return data if isinstance(data, DataView) else DataView(Path(data))


def load_run(data: "str | Path | DataView", folder: str) -> tuple[pd.DataFrame, dict, dict]:
    """``DataView.run`` of ``folder`` under ``data`` (a data folder or a view of one)."""
    return view_of(data).run(folder)


def load_test_log(data: "str | Path | DataView", folder: str) -> pd.DataFrame:
    """``DataView.test_log`` of ``folder`` under ``data`` (a data folder or a view of one)."""
    return view_of(data).test_log(folder)
