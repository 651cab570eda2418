"""The reference runs of the reproduction check, read from data/ and verified first: a quick
rerun's reference ensemble (the ``ensemble`` family of replication.experiments), each run's
numeric platform as its manifest records it, and a run's curve statistics (replication.ensemble)
from its published blocks."""

from __future__ import annotations

import json
from pathlib import Path

from replication import rundir, runfiles
from replication.dataview import DataView, view_for, view_of
from replication.ensemble import curve_statistics
from replication.experiments import EXPERIMENTS, Run, resolve
from replication.metrics import blocks, frame_csv_bytes
from replication.runconfig import RunConfig
from replication.rundir import RunFileError


def platform_of(manifest: dict) -> str | None:
    """The numeric platform id a manifest records, or None."""
    rec = manifest.get("numeric_platform")
    return rec["id"] if isinstance(rec, dict) and rec.get("id") else None


def verified(folder: Path, view: DataView | None = None) -> Path:
    """``folder`` if every file of it matches its manifest; RunFileError naming the first problem.
    ``view``: the DataView to read through (its files are then read from disk once in all)."""
    v, rel = view_for(folder, view)
    problems = v.problems(rel)
    if problems:
        raise RunFileError(f"{folder}: a reference run disagrees with its manifest: {problems[0]}"
                           + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else "") + "; it is not used")
    return folder


def ensemble_of(cfg: RunConfig) -> str | None:
    """The reference ensemble (replication.experiments, family "ensemble") whose runs have every
    setting of ``cfg`` but the experiment's name, the seed and the length; None if there is none."""

    def key(d: dict) -> str:
        return json.dumps({k: v for k, v in d.items() if k not in ("experiment", "seed", "episodes")}, sort_keys=True)

    mine = key(cfg.to_dict())
    for name, e in EXPERIMENTS.items():
        if e.family == "ensemble" and key(resolve(name, cfg.seed).to_dict()) == mine:
            return name
    return None


def ensemble_runs(name: str, data) -> dict[str, list[tuple[int, Path]]]:
    """Numeric platform (as each run's manifest records it) -> [(seed, folder)] of the ensemble
    ``name``'s published runs in ``data`` (a data folder or a DataView), each verified against its
    manifest."""

    view = view_of(data)
    out: dict[str, list[tuple[int, Path]]] = {}
    for seed in EXPERIMENTS[name].seeds:
        d = view.dir / Run(name, seed).id
        if not rundir.is_finished(d):
            continue
        verified(d, view)
        platform = platform_of(view.manifest(Run(name, seed).id))
        out.setdefault(platform or "not recorded", []).append((seed, d))
    return out


def curve_of(run: Path, episodes: int, view: DataView | None = None) -> dict[str, float]:
    """The curve statistics (replication.ensemble.curve_statistics) of a run folder's first
    ``episodes`` episodes, from its blocks as published (6 significant digits). A published run is
    read through ``view`` where the folder lies below it, its files checked against its manifest; a
    folder without a manifest (the rerun ``reproduce`` has just trained) is read as it is."""
    import io

    import pandas as pd


    d = Path(run)
    if not (d / runfiles.MANIFEST).exists():
        log = pd.read_csv(d / runfiles.BLOCKS) if (d / runfiles.BLOCKS).exists() else pd.read_csv(d / runfiles.LOG)
        has_blocks = (d / runfiles.BLOCKS).exists()
    else:
        v, rel = view_for(d, view)
        has_blocks = runfiles.BLOCKS in v.outputs(rel)
        log = v.csv(rel, runfiles.BLOCKS if has_blocks else runfiles.LOG)
    b = log if has_blocks else pd.read_csv(io.BytesIO(frame_csv_bytes(blocks(log))))
    return curve_statistics(b[b["first_episode"] < episodes], episodes)
