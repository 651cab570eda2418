"""One read-only view of a data folder: each file read at most once, and checked before use.

``DataView(data_dir)`` hands out a published run's manifest, configuration, test statistics and
compact training log, by folder or by (experiment, seed). The first read of a run's file checks it
against the sha256 its manifest records (``DataError`` otherwise: a damaged or edited copy is never
used); later reads of the same file come from memory. ``reads`` counts the reads from disk per
path, so a caller can show that no file was read twice.

Frames and objects handed out are the view's own: treat them as read-only.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections import Counter
from pathlib import Path

import pandas as pd

from replication.runfiles import BLOCKS, CONFIG, LOG, MANIFEST, TEST_STATS


class DataError(ValueError):
    """A file of data/ that is missing from its manifest or differs from the digest it records."""


class DataView:
    def __init__(self, data_dir: Path):
        self.dir = Path(data_dir)
        self.reads: Counter[str] = Counter()
        self._raw: dict[Path, bytes] = {}
        self._parsed: dict[tuple[Path, str], object] = {}

    # ------------------------------------------------------------------ files
    def _read(self, path: Path) -> bytes:
        if path not in self._raw:
            self.reads[str(path)] += 1
            self._raw[path] = path.read_bytes()
        return self._raw[path]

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
        if hashlib.sha256(data).hexdigest() != want:
            raise DataError(f"{path}: sha256 does not match its manifest (a damaged or edited copy); restore it from git")
        return data

    def json(self, folder: str | Path, name: str):
        key = (self.dir / folder / name, "json")
        if key not in self._parsed:
            self._parsed[key] = json.loads(self.raw(folder, name))
        return self._parsed[key]

    def csv(self, folder: str | Path, name: str) -> pd.DataFrame:
        key = (self.dir / folder / name, "csv")
        if key not in self._parsed:
            compression = "gzip" if name.endswith(".gz") else None
            self._parsed[key] = pd.read_csv(io.BytesIO(self.raw(folder, name)), compression=compression)
        return self._parsed[key]

    def sealed(self, name: str, remake: str) -> dict | None:
        """A sealed JSON file at the data folder's top (replication.provenance.read_sealed), or None
        if there is none; DataError if its sha256 does not match."""
        from replication.provenance import read_sealed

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
            outputs = self.manifest(folder).get("outputs") or {}
            if BLOCKS in outputs:
                self._parsed[key] = self.csv(folder, BLOCKS)
            else:
                from replication.metrics import blocks

                self._parsed[key] = blocks(self.csv(folder, LOG))
        return self._parsed[key]
