"""The state of data/ and of work folders: whether a published run is current, what a work folder
holds, data/index.json, and ``verify``, the check of a data folder against its manifests,
index.json and certified.json.

Used by the local scheduler (``replication.replicate``), the cluster scheduler
(``replication.cluster``), ``certify`` (``replication.fingerprint``) and the command line. A run's
configuration comes from the caller (the registry's, or the reduced-length one of ``--quick``).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

from replication import rundir, runfiles
from replication.numerics import platform_id
from replication.provenance import REPO_DIR, atomic_write_json, certificate_problems, equivalent_versions, read_sealed, sha256_file
from replication.runfiles import BEHAVIOUR, CERTIFIED, INDEX, MUTATION_PANEL, TOP_FILES


def run_status(folder: Path, cfg) -> str:
    """"current", "missing", or "stale: <why>" (or "incomplete: <why>": only test-phase outputs
    lack; "corrupt: <why>": a file disagrees with the manifest, which no training should paper
    over) for a published run folder that should hold the run of configuration ``cfg``."""
    d = Path(folder)
    if not (d / runfiles.MANIFEST).exists():
        return "missing"
    try:
        m = json.loads((d / runfiles.MANIFEST).read_text())
    except (OSError, ValueError):
        return "stale: manifest unreadable"
    if not isinstance(m, dict):
        return "stale: manifest corrupt"
    if m.get("config_digest") != cfg.digest():
        return "stale: configuration changed"
    if m.get("code_version") not in equivalent_versions():
        return "stale: code changed"
    if "test" not in m:
        return "stale: no test episodes"
    missing = [f for f in rundir.published_files(d) if not (d / f).exists()]
    if missing and set(missing) <= set(runfiles.TEST_EXTRAS):
        return "incomplete: no test-phase outputs"
    if missing:
        return f"stale: missing {', '.join(missing)}"
    problems = rundir.manifest_problems(d)
    if problems:
        return f"corrupt: {problems[0]}" + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else "")
    return "current"


def work_state(work: Path, cfg) -> str:
    """What a work folder holds for ``cfg``: "tested", "trained" (training finished, no test),
    "resumable", "fresh" (nothing), or "unusable: <why>" (another configuration or code)."""
    if not work.exists() or not any(p.name != runfiles.LOCK for p in work.iterdir()):
        return "fresh"
    try:
        stored = json.loads((work / runfiles.CONFIG).read_text())
    except (OSError, ValueError):
        return "unusable: no readable config.json"
    if stored != cfg.to_dict():
        return "unusable: another configuration"
    if rundir.is_finished(work):
        try:
            m = json.loads((work / runfiles.MANIFEST).read_text())
        except (OSError, ValueError):
            return "unusable: manifest unreadable"
        if not isinstance(m, dict):
            return "unusable: manifest corrupt"
        if m.get("code_version") not in equivalent_versions():
            return "unusable: trained by other code"
        return "tested" if "test" in m else "trained"
    cv = rundir.checkpoint_code_version(work)
    if cv is not None and cv not in equivalent_versions():
        return "unusable: checkpoint of other code"
    return "resumable"


def discard(work: Path) -> None:
    """Remove a work folder that cannot give a current run, under its lock (RunError if a process
    is writing it)."""
    with rundir.lock(work):
        shutil.rmtree(work)


def update_index(data_dir: Path, run_id: str, manifest: dict | None = None) -> None:
    """Record in data_dir/index.json the sha256 of run ``run_id``'s manifest (the file is read again;
    ``manifest`` is not used)."""
    path = Path(data_dir) / INDEX
    index = json.loads(path.read_text()) if path.exists() else {}
    index[run_id] = sha256_file(Path(data_dir) / run_id / runfiles.MANIFEST)
    atomic_write_json(path, dict(sorted(index.items())))


def fmt_eta(seconds: float) -> str:
    """A time left, as "N min" or "H h MM min"."""
    m = int(seconds // 60)
    return f"{m // 60} h {m % 60:02d} min" if m >= 60 else f"{m} min"


def run_folders(root: Path) -> tuple[list[Path], list[str]]:
    """Run folders (those holding a manifest) under ``root``, and stray entries: files other than
    TOP_FILES at the top, files in folders that are not runs, folders that hold no run."""
    runs, stray = [], []

    def walk(d: Path, top: bool) -> bool:
        if (d / runfiles.MANIFEST).exists():
            runs.append(d)
            return True
        has_run = False
        for p in sorted(d.iterdir()):
            if p.is_symlink():
                stray.append(f"{p}: a symbolic link (a data folder holds its own files only)")
            elif p.is_dir():
                has_run |= walk(p, False)
            elif not (top and p.name in TOP_FILES):
                stray.append(f"{p}: stray file (not part of any run)")
        if not has_run and not top:
            stray.append(f"{d}: stray folder (holds no run)")
        return has_run

    walk(root, True)
    return runs, stray


def _certificate_problems(data_dir: Path, runs: list[Path]) -> list[str]:
    """What is wrong with a data folder's certified.json: its structure (replication.provenance.
    certificate_problems), and what a manifest that records a certification (a fingerprint or a
    certified stamp) needs from it: that entry of its code version, and a record of the numeric
    platform it was made on. The file may be absent, except from this checkout's own data/ (the
    code versions this checkout reproduces are read from there)."""
    path = Path(data_dir) / CERTIFIED
    if not path.exists() and Path(data_dir).resolve() != (REPO_DIR / "data").resolve():
        return []
    problems = certificate_problems(path)
    if problems:
        return problems
    cert = json.loads(path.read_text())
    versions, platforms = cert["code_versions"], cert["platforms"]
    for d in runs:
        try:
            m = json.loads((d / runfiles.MANIFEST).read_text())
        except (OSError, ValueError):
            continue  # reported with the run
        if not isinstance(m, dict) or not ({"fingerprint", "certified"} & set(m)):
            continue
        stamp = m.get("certified") if isinstance(m.get("certified"), dict) else {}
        claims = {**stamp, **({"fingerprint": m["fingerprint"]} if "fingerprint" in m else {})}
        entry = versions.get(m.get("code_version"))
        if entry is None:
            problems.append(f"{path}: does not certify code version {str(m.get('code_version'))[:12]}, "
                            f"which {d / runfiles.MANIFEST} records as certified")
        elif any(entry.get(k) != v for k, v in claims.items()):
            problems.append(f"{path}: its entry for code version {m['code_version'][:12]} disagrees with the "
                            f"certification {d / runfiles.MANIFEST} records")
        made_on = _platform_of(m)
        if made_on is not None and made_on not in platforms:
            problems.append(f"{path}: has no record of platform {made_on}, on which {d / runfiles.MANIFEST} was made")
    return problems


def _platform_of(manifest: dict) -> str | None:
    """The platform id of a manifest's numeric platform, named from its description by the current
    ``platform_id`` (the "id" a manifest stores is the name at the time it was written)."""
    p = manifest.get("numeric_platform")
    if not isinstance(p, dict):
        return None

    try:
        return platform_id(p)
    except (KeyError, TypeError, AttributeError):
        return p.get("id")


def _sealed_problems(data_dir: Path) -> list[str]:
    """The data folder's top files that carry their own sha256 (replication.provenance.read_sealed):
    each must match it."""

    out = []
    for name in (MUTATION_PANEL, BEHAVIOUR):
        path = data_dir / name
        if path.exists():
            try:
                command = json.loads(path.read_text()).get("command", "its command")
            except (OSError, ValueError, AttributeError):
                command = "its command"
            try:
                read_sealed(path, command)
            except ValueError as err:
                out.append(str(err))
    return out


def verify(target: Path = Path("data")) -> int:
    """Check a data folder (every run, data/index.json, data/certified.json, stray entries) or one
    run folder against the manifests' sha256. A run folder that lies in a data folder is also checked
    against that folder's index.json and certified.json. Prints one line per problem and a summary;
    0 if all is well."""
    target = Path(target)
    if not target.is_dir():
        print(f"verify: {target} is not a folder", file=sys.stderr)
        return 1
    if (target / runfiles.MANIFEST).exists() or (target / runfiles.MANIFEST).is_symlink():  # one run folder
        runs, stray = [target], []
        data_dir = next((d for d in target.resolve().parents if (d / INDEX).exists()), None)
        whole = False
    else:
        (runs, stray), data_dir, whole = run_folders(target), target, True
    problems = list(stray)
    for d in runs:
        problems += rundir.manifest_problems(d)
    if data_dir is not None and runs:
        problems += _index_problems(data_dir, runs, whole)
        problems += _certificate_problems(data_dir, runs)
    if whole:
        problems += _sealed_problems(target)
    checked = 0
    for d in runs:
        try:
            checked += len(json.loads((d / runfiles.MANIFEST).read_text()).get("outputs", {}))
        except (OSError, ValueError, AttributeError):
            pass
    for line in problems:
        print(f"MISMATCH {line}")
    for d in runs:
        if rundir.lock_holder(d) == "":
            print(f"note: {d / runfiles.LOCK} was left by a command that was killed (no process holds it); "
                  "it is not an output, and the next command on the run removes it")
    if not runs:
        print(f"verify: no run folders under {target}/")
        return 1
    verdict = "OK" if not problems else f"{len(problems)} problem(s)"
    print(f"verified {checked} files in {len(runs)} run(s) under {target}/: {verdict}")
    return 0 if not problems else 1


def _index_problems(data_dir: Path, runs: list[Path], whole: bool) -> list[str]:
    """What in ``data_dir``/index.json disagrees with ``runs`` (each run's manifest sha256 is
    recorded there); with ``whole`` (all of the folder's runs are given) also entries without a run."""
    index = Path(data_dir) / INDEX
    try:
        recorded = json.loads(index.read_text())
    except (OSError, ValueError):
        return [f"{index}: missing or unreadable (it records each run's manifest sha256)"]
    if not (isinstance(recorded, dict) and all(isinstance(v, str) and len(v) == 64 for v in recorded.values())):
        return [f"{index}: corrupt (not a map of run id to a manifest's sha256)"]
    problems = []
    ids = {os.path.relpath(d.resolve(), Path(data_dir).resolve()): d for d in runs}
    for rid, d in ids.items():
        if rid not in recorded:
            problems.append(f"{d / runfiles.MANIFEST}: run not in {index}")
        elif not (d / runfiles.MANIFEST).is_file() or sha256_file(d / runfiles.MANIFEST) != recorded[rid]:
            problems.append(f"{d / runfiles.MANIFEST}: edited (its sha256 differs from {index})")
    if whole:
        problems += [f"{index}: lists {rid}, which is not in {data_dir}/" for rid in recorded if rid not in ids]
    return problems
