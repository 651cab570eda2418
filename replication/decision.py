"""A decision a pre-registered study records in paper/: read once, recorded once, never changed.

The sensitivity study records its stage-1 selection (paper/sensitivity-selection.json) and its
chosen constants (paper/selected-constants.json); the mechanism study records step 1's outcome
(paper/mechanism-step1.json). ``Decision`` is the one reader and writer of such a file:

- ``read()`` returns the recorded dict, or {} while nothing is recorded. The file is read from disk
  once per process for as long as its size and modification time stay the same (``reads`` counts
  the reads), so a report build that asks a hundred times reads it once.
- ``record(value, same)`` writes it once. Called again, it leaves the file as it is if the new
  value agrees on the keys ``same`` (all keys but ``date`` by default), and refuses a different one
  with ``EXIT_REFUSED``: a recorded decision is changed only by removing its file by hand.

A file that exists but is not a JSON object is an error (``DecisionError``), not "nothing recorded":
the registry's plans depend on these files, and a damaged one must not silently shrink them.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from replication.provenance import REPO_DIR, atomic_write_json

EXIT_REFUSED = 2
"""Exit status of a command whose result differs from the decision already recorded."""


class DecisionError(ValueError):
    """A decision file that exists but cannot be read as a JSON object."""


class Decision:
    def __init__(self, name: str | Path, rule: str, repo_dir: Path | None = None):
        self.name, self.rule = Path(name), rule
        self.repo_dir = Path(repo_dir) if repo_dir is not None else REPO_DIR
        self.reads = 0
        self._cached: tuple[tuple[int, int], dict] | None = None

    @property
    def path(self) -> Path:
        return self.repo_dir / self.name

    def at(self, repo_dir: Path | None) -> "Decision":
        """The same decision in another checkout (``repo_dir``; None: this one)."""
        if repo_dir is None or Path(repo_dir) == self.repo_dir:
            return self
        return Decision(self.name, self.rule, repo_dir)

    def read(self) -> dict:
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            self._cached = None
            return {}
        stamp = (st.st_size, st.st_mtime_ns)
        if self._cached is None or self._cached[0] != stamp:
            self.reads += 1
            try:
                value = json.loads(self.path.read_text())
            except ValueError as err:
                raise DecisionError(f"{self.path}: not valid JSON ({err}); restore it from git") from None
            if not isinstance(value, dict):
                raise DecisionError(f"{self.path}: holds a {type(value).__name__}, not a recorded decision; restore it from git")
            self._cached = (stamp, value)
        return self._cached[1]

    def record(self, value: dict, same: tuple[str, ...] | None = None) -> int:
        """Write ``value`` unless a decision is recorded already; 0 if written or equal on ``same``
        (default: every key but ``date``), ``EXIT_REFUSED`` if the recorded one differs."""
        old = self.read() if self.path.exists() else None
        if old is not None:
            keys = same if same is not None else sorted((set(old) | set(value)) - {"date"})
            if {k: old.get(k) for k in keys} == {k: value.get(k) for k in keys}:
                print(f"{self.name} already records this result ({old.get('date', 'undated')}); left as it is")
                return 0
            print(f"error: {self.name} records another result than these data give; a recorded decision is not "
                  f"changed ({self.rule}): check data/, or remove the file if it was made by mistake", file=sys.stderr)
            return EXIT_REFUSED
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(self.path, value)
        print(f"written to {self.name}")
        return 0
