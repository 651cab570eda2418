"""The reference runs of the reproduction check, read from data/ and verified first: a quick
rerun's reference ensemble (the ``ensemble`` family of replication.experiments), each run's
numeric platform as its manifest records it, and a run's curve statistics (replication.ensemble)
from its published blocks."""

from __future__ import annotations

import json
from pathlib import Path

from replication import rundir as R
from replication.runconfig import RunConfig
from replication.rundir import RunFileError


def platform_of(manifest: dict) -> str | None:
    """The numeric platform id a manifest records, or None."""
    rec = manifest.get("numeric_platform")
    return rec["id"] if isinstance(rec, dict) and rec.get("id") else None


def verified(folder: Path) -> Path:
    """``folder`` if every file of it matches its manifest; RunFileError naming the first problem."""
    problems = R.manifest_problems(folder)
    if problems:
        raise RunFileError(f"{folder}: a reference run disagrees with its manifest: {problems[0]}"
                           + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else "") + "; it is not used")
    return folder


def ensemble_of(cfg: RunConfig) -> str | None:
    """The reference ensemble (replication.experiments, family "ensemble") whose runs have every
    setting of ``cfg`` but the experiment's name, the seed and the length; None if there is none."""
    from replication.experiments import EXPERIMENTS, resolve

    def key(d: dict) -> str:
        return json.dumps({k: v for k, v in d.items() if k not in ("experiment", "seed", "episodes")}, sort_keys=True)

    mine = key(cfg.to_dict())
    for name, e in EXPERIMENTS.items():
        if e.family == "ensemble" and key(resolve(name, cfg.seed).to_dict()) == mine:
            return name
    return None


def ensemble_runs(name: str, data_dir: Path) -> dict[str, list[tuple[int, Path]]]:
    """Numeric platform (as each run's manifest records it) -> [(seed, folder)] of the ensemble
    ``name``'s published runs in ``data_dir``, each verified against its manifest."""
    from replication.experiments import EXPERIMENTS, Run

    out: dict[str, list[tuple[int, Path]]] = {}
    for seed in EXPERIMENTS[name].seeds:
        d = Path(data_dir) / Run(name, seed).id
        if not R.is_finished(d):
            continue
        verified(d)
        platform = platform_of(R.read_json(d / R.MANIFEST, "manifest"))
        out.setdefault(platform or "not recorded", []).append((seed, d))
    return out


def curve_of(run: Path, episodes: int) -> dict[str, float]:
    """The curve statistics (replication.ensemble.curve_statistics) of a run folder's first
    ``episodes`` episodes, from its blocks as published (6 significant digits)."""
    import io

    import pandas as pd

    from replication.ensemble import curve_statistics
    from replication.metrics import blocks, frame_csv_bytes

    d = Path(run)
    if (d / R.BLOCKS).exists():
        b = pd.read_csv(d / R.BLOCKS)
    else:
        b = pd.read_csv(io.BytesIO(frame_csv_bytes(blocks(pd.read_csv(d / R.LOG)))))
    return curve_statistics(b[b["first_episode"] < episodes], episodes)
