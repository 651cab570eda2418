"""``make replicate``: run every experiment that data/ lacks or holds stale, then check data/.

Each experiment of ``PLAN`` trains (seed 0) in its own working folder under runs/ (checkpoints
live there, never in git), then plays its test episodes, and its outputs are copied into
data/<experiment>/ with the manifest. A run is current when its manifest's configuration digest
and code version equal what the code in this checkout would produce. Stopping (Ctrl-C) sends
SIGTERM to the running jobs, which checkpoint and exit; the next call resumes them.

``--quick`` runs the same plan at reduced length (``QUICK``) into scratch/quick/, to see the whole
pipeline work in a few minutes.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from replication.experiments import EXPERIMENTS, resolve
from replication.provenance import code_version, sha256_file
from replication.train import CONFIG, CKPT, CKPT_OLD, LOG, MANIFEST, POLICY

# longest first, so that two jobs finish close together
PLAN = ("long", "main", "control", "sweep-nd4", "sweep-nd2", "sweep-nd1", "sweep-nd0")
SEED = 0
DATA_FILES = (CONFIG, LOG, POLICY, "test_episodes.csv.gz", "test_stats.json", MANIFEST)
QUICK_DIR = Path("scratch/quick")
QUICK = {
    "episodes": 300,
    "long_episodes": 450,
    "test_episodes": 100,
    "set": {"learning_starts": 2500, "batch_size": 256, "buffer_size": 100_000, "checkpoint_every": 100, "n_worlds": 50},
}


def run_config(exp: str, quick: bool):
    if quick:
        n = QUICK["long_episodes"] if exp == "long" else QUICK["episodes"]
        return resolve(exp, SEED, n, dict(QUICK["set"]))
    return resolve(exp, SEED)


def status(exp: str, data_dir: Path, quick: bool) -> str:
    """"current", "missing", or "stale: <why>" for data/<exp>."""
    d = data_dir / exp
    if not (d / MANIFEST).exists():
        return "missing"
    m = json.loads((d / MANIFEST).read_text())
    cfg = run_config(exp, quick)
    if m.get("config_digest") != cfg.digest():
        return "stale: configuration changed"
    if m.get("code_version") != code_version():
        return "stale: code changed"
    missing = [f for f in DATA_FILES if not (d / f).exists()]
    if missing:
        return f"stale: missing {', '.join(missing)}"
    return "current"


def _work_dir_usable(work: Path, cfg) -> bool:
    """Can the working folder be resumed (same configuration, checkpoint of this code)?
    A finished folder is never resumed: it is either published as it is (see ``replicate``) or
    trained again."""
    if not (work / CONFIG).exists() or (work / MANIFEST).exists():
        return False
    if json.loads((work / CONFIG).read_text()) != cfg.to_dict():
        return False
    for name in (CKPT, CKPT_OLD):
        meta = work / name / "meta.json"
        if meta.exists():
            return json.loads(meta.read_text()).get("code_version") == code_version()
    return True  # stopped before its first checkpoint: resume starts it over


def _command(exp: str, work: Path, cfg, quick: bool) -> list[str]:
    cmd = [sys.executable, "-m", "replication", "train", exp, "--seed", str(SEED), "--out", str(work),
           "--no-progress", "--test-episodes", str(QUICK["test_episodes"] if quick else cfg.run.test_episodes)]
    if quick:
        cmd += ["--episodes", str(cfg.episodes)] + [a for k, v in QUICK["set"].items() for a in ("--set", f"{k}={v}")]
    if (work / CONFIG).exists():
        cmd.append("--resume")
    return cmd


def _episodes_done(work: Path) -> int:
    try:
        return int(json.loads((work / "progress.json").read_text())["episode"])
    except (OSError, ValueError, KeyError):
        return 0


def publish(work: Path, dest: Path) -> None:
    """Copy a finished run's outputs into data/<exp>/ (replacing an older copy at once)."""
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name in DATA_FILES:
        shutil.copy2(work / name, tmp / name)
    old = dest.with_name(dest.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if dest.exists():
        os.replace(dest, old)
    os.replace(tmp, dest)
    shutil.rmtree(old, ignore_errors=True)


def replicate(jobs: int = 1, quick: bool = False, data_dir: Path = Path("data"), only=None, dry_run: bool = False) -> int:
    from tqdm import tqdm

    if quick:
        data_dir = QUICK_DIR / "data"
    runs_dir = (QUICK_DIR if quick else Path(".")) / "runs"
    plan = list(only) if only else list(PLAN)
    unknown = [e for e in plan if e not in EXPERIMENTS]
    if unknown:
        from replication.env.config import ConfigError

        raise ConfigError(f"unknown experiment(s) {unknown}; known: {', '.join(EXPERIMENTS)}")
    todo = []
    for exp in plan:
        st = status(exp, data_dir, quick)
        print(f"  {exp:<10} {st}")
        if st != "current":
            todo.append(exp)
    if not todo:
        print(f"every experiment in {data_dir}/ is current")
        return 0
    if dry_run:
        return 0
    cfgs = {e: run_config(e, quick) for e in todo}
    total = sum(c.episodes for c in cfgs.values())
    pending = list(todo)
    running: dict[str, tuple[subprocess.Popen, Path, object]] = {}
    failed = []
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True
        for proc, _, _ in running.values():
            proc.send_signal(signal.SIGTERM)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    seen = {e: 0 for e in todo}  # episodes done per experiment (never goes back)
    bar = tqdm(total=total, unit="ep", desc=f"replicate ({len(todo)} runs, {jobs} at once)", dynamic_ncols=True, smoothing=0.02)
    try:
        while pending or running:
            while pending and len(running) < jobs and not stop["flag"]:
                exp = pending.pop(0)
                work = runs_dir / exp
                if status(exp, runs_dir, quick) == "current":  # finished earlier, not yet published
                    publish(work, data_dir / exp)
                    seen[exp] = cfgs[exp].episodes
                    tqdm.write(f"published {exp} from {work}")
                    continue
                if work.exists() and not _work_dir_usable(work, cfgs[exp]):
                    shutil.rmtree(work)
                work.parent.mkdir(parents=True, exist_ok=True)
                log = open(runs_dir / f"{exp}.log", "ab")
                proc = subprocess.Popen(_command(exp, work, cfgs[exp], quick), stdout=log, stderr=subprocess.STDOUT,
                                        start_new_session=True)
                running[exp] = (proc, work, log)
                tqdm.write(f"started {exp} ({cfgs[exp].episodes:,} episodes; log {runs_dir / (exp + '.log')})")
            time.sleep(0.5)
            for e, (_, w, _) in running.items():
                seen[e] = max(seen[e], _episodes_done(w))
            bar.n = min(sum(seen.values()), total)
            bar.refresh()
            for exp in [e for e, (p, _, _) in running.items() if p.poll() is not None]:
                proc, work, log = running.pop(exp)
                log.close()
                if proc.returncode == 0:
                    publish(work, data_dir / exp)
                    seen[exp] = cfgs[exp].episodes
                    tqdm.write(f"finished {exp}: {data_dir / exp}")
                elif not stop["flag"]:
                    failed.append(exp)
                    tqdm.write(f"FAILED {exp} (exit {proc.returncode}); see {runs_dir / (exp + '.log')}")
    finally:
        bar.close()
        for s, h in old.items():
            signal.signal(s, h)
    if stop["flag"]:
        print("stopped; run the same command again to resume", file=sys.stderr)
        return 130
    if failed:
        return 1
    return verify(data_dir)


def manifest_problems(run: Path) -> list[str]:
    """What in one run folder disagrees with its manifest: missing, changed or unlisted files."""
    mpath = run / MANIFEST
    if not mpath.exists():
        return [f"{run}: no {MANIFEST}"]
    outputs = json.loads(mpath.read_text()).get("outputs", {})
    problems = []
    for name, rec in outputs.items():
        p = run / name
        if not p.exists():
            problems.append(f"{p}: listed in the manifest but missing")
        elif sha256_file(p) != rec["sha256"]:
            problems.append(f"{p}: sha256 does not match the manifest")
    for p in run.iterdir():
        if p.is_file() and p.name != MANIFEST and p.name not in outputs:
            problems.append(f"{p}: not listed in the manifest")
    return problems


def verify(data_dir: Path = Path("data")) -> int:
    """Check every file in data/ against its manifest's sha256; 0 if all match."""
    data_dir = Path(data_dir)
    runs = sorted(p for p in data_dir.iterdir() if p.is_dir()) if data_dir.exists() else []
    problems = [line for d in runs for line in manifest_problems(d)]
    checked = sum(len(json.loads((d / MANIFEST).read_text()).get("outputs", {})) for d in runs if (d / MANIFEST).exists())
    for line in problems:
        print(f"MISMATCH {line}")
    print(f"verified {checked} files in {len(runs)} runs under {data_dir}/: {'OK' if not problems else f'{len(problems)} problem(s)'}")
    return 0 if not problems and runs else 1
