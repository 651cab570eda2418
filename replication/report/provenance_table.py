"""REPORT.md's account of where the runs come from: every (code version, numeric platform) pair that
made a run of data/, with its runs, the groups they belong to, the commits they started from, and
whether data/certified.json certifies the code version and holds a record of the platform.

The runs are those data/index.json publishes, grouped as in the compute table
(``replication.compute.compute_group``). A platform is named from its manifest's description by
``replication.numerics.platform_id``, as verify and certified.json name it (older manifests store an
older form of the id). Manifests record no date of making; the dates shown are certified.json's.

What the table rests on is checked before use, from the bytes the report's DataView read, so no
file is read twice: each manifest against the sha256 index.json records for it, certified.json
against its own digest. A mismatch is a ``DataError``, as for any damaged file of data/.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter, defaultdict

import pandas as pd

from replication.compute import COMPUTE_GROUPS, compute_group
from replication.dataview import DataError, DataView
from replication.numerics import platform_id, short_label
from replication.provenance import certificate_problems
from replication.runfiles import CERTIFIED, INDEX, MANIFEST

PROVENANCE_HEADING = "## Where the runs come from: code versions and numeric platforms"
PROVENANCE_COLUMNS = ["code version", "numeric platform", "platform id", "runs", "groups of runs", "started from",
           "code version certified", "platform recorded"]
PROVENANCE_CAPTION = (
    "A run's *code version* is a digest of the code that decides its bytes (the training step, the test episodes "
    "and every module they import, comments and docstrings left out), so the same settings, seed and code version "
    "train the same way; its *numeric platform* is what decides how the machine rounds that arithmetic (CPU "
    "architecture and vendor, torch's kernel instruction set, the BLAS, kernel overrides, torch and numpy versions, "
    "thread count), and the same code and seed give byte-identical runs only on the same platform. *Certified*: "
    "`data/certified.json` records that the code version gives the behavioural fingerprints of the code that made "
    "data/ (with the date it did); *platform recorded*: it holds that platform's fingerprints. *Started from*: the "
    "commits the runs began at (their manifests' git state); manifests record no date, so git dates them. "
    "From every manifest that `data/index.json` lists, each checked against the sha256 recorded there."
)
SHOWN_COMMITS = 3
"""Commits named per row; the rest are counted."""


def verified_manifests(view: DataView) -> dict[str, dict]:
    """Run id -> manifest of every run data/index.json lists, each checked against the sha256 the
    index records for it (DataError if one differs or is missing)."""
    out = {}
    for rid, want in view.index().items():
        path = view.dir / rid / MANIFEST
        manifest = view.manifest(rid)
        if manifest is None:
            raise DataError(f"{path}: missing, though {view.dir / INDEX} lists the run")
        if hashlib.sha256(view.unchecked_bytes(path)).hexdigest() != want:
            raise DataError(f"{path}: its sha256 differs from the one {view.dir / INDEX} records (an edited or "
                            "damaged copy); restore it from git")
        out[rid] = manifest
    return out


def verified_certificates(view: DataView) -> dict | None:
    """The data folder's certified.json, checked against its own digest and for the structure
    certify writes (provenance.certificate_problems), or None if it has none."""
    path = view.dir / CERTIFIED
    if not path.exists():
        return None
    data = view.unchecked_bytes(path)
    problems = certificate_problems(path, data)
    if problems:
        raise DataError("; ".join(problems))
    return json.loads(data)


def manifest_platform(manifest: dict) -> tuple[str, str]:
    """(platform id, short label) of a manifest's numeric platform, named from its description."""
    p = manifest.get("numeric_platform")
    if not isinstance(p, dict):
        return "not recorded", "not recorded"
    try:
        return platform_id(p), short_label(p)
    except (KeyError, TypeError, AttributeError):
        return str(p.get("id", "not recorded")), short_label(p)


def _n(count: int, noun: str) -> str:
    return f"{count:,} {noun}" + ("" if count == 1 else "s")


def _groups(counts: Counter) -> str:
    order = {g: i for i, g in enumerate(COMPUTE_GROUPS)}
    return ", ".join(f"{g} ({n})" for g, n in sorted(counts.items(), key=lambda kv: (order.get(kv[0], len(order)), kv[0])))


def _commits(counts: Counter) -> str:
    named = [f"`{c[:7]}`" for c, _ in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))]
    more = len(named) - SHOWN_COMMITS
    return ", ".join(named[:SHOWN_COMMITS]) + (f" and {more} more" if more > 0 else "")


def provenance_frame(view: DataView) -> pd.DataFrame:
    """One row per (code version, numeric platform) among the published runs (``PROVENANCE_COLUMNS``,
    cells as the report prints them), oldest certification first, uncertified code versions last."""
    cert = verified_certificates(view)
    versions = (cert or {}).get("code_versions", {})
    platforms = (cert or {}).get("platforms", {})
    runs: dict[tuple[str, str], dict] = defaultdict(lambda: {"runs": 0, "groups": Counter(), "commits": Counter()})
    labels = {}
    for rid, m in verified_manifests(view).items():
        pid, label = manifest_platform(m)
        labels[pid] = label
        row = runs[(str(m.get("code_version")), pid)]
        row["runs"] += 1
        row["groups"][compute_group(rid, m.get("experiment", ""), m.get("seed", 0))] += 1
        row["commits"][(m.get("git") or {}).get("commit") or "unknown"] += 1

    def certified(cv: str) -> str:
        if cert is None:
            return "no certified.json"
        entry = versions.get(cv)
        return "no" if entry is None else "yes" + (f" ({entry['date']})" if entry.get("date") else "")

    def order(key):
        cv, pid = key
        return (versions.get(cv, {}).get("date") or "9999", cv, pid)

    rows = [[f"`{cv[:12]}`", labels[pid], f"`{pid}`", r["runs"], _groups(r["groups"]), _commits(r["commits"]),
             certified(cv), "no certified.json" if cert is None else ("yes" if pid in platforms else "no")]
            for (cv, pid), r in sorted(runs.items(), key=lambda kv: order(kv[0]))]
    return pd.DataFrame(rows, columns=PROVENANCE_COLUMNS)


def provenance_section(view: DataView) -> list[str]:
    """The report's section: heading, caption, a sentence of totals and the table (Markdown lines)."""
    frame = provenance_frame(view)
    if frame.empty:
        return [PROVENANCE_HEADING, "", f"{view.dir / INDEX} lists no run.", ""]
    versions = frame.drop_duplicates("code version")["code version certified"]
    certified = ("the folder has no certified.json" if (versions == "no certified.json").all()
                 else f"{versions.str.startswith('yes').sum()} of them certified")
    totals = (f"data/index.json lists {_n(frame['runs'].sum(), 'run')}, made by {_n(len(versions), 'code version')} "
              f"({certified}) on {_n(frame['platform id'].nunique(), 'numeric platform')}: {_n(len(frame), 'pair')}.")
    lines = ["| " + " | ".join(PROVENANCE_COLUMNS) + " |", "|" + "---|" * len(PROVENANCE_COLUMNS)]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return [PROVENANCE_HEADING, "", PROVENANCE_CAPTION, "", totals, "", *lines, ""]
