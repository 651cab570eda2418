"""``make replicate``: run every run of a plan that data/ lacks or holds stale, then check data/.

Each run trains in its own work folder under runs/<run id>/ (checkpoints live there, never in
git), plays its test episodes, and its outputs are published into data/<run id>/ with the
manifest (replication.rundir.publish). A run is current when its manifest's configuration digest
equals what this checkout's registry gives, and its code version is one this checkout reproduces
(the same, or certified by the behavioural fingerprints: replication.fingerprint).

A run whose training finished but whose test episodes did not only plays its test episodes next
time: finished training is never thrown away. Stopping (Ctrl-C or SIGTERM) tells the running jobs
to checkpoint, waits for them, and exits 130; the next call resumes them.

``--quick`` runs the paper plan at reduced length (``QUICK``) into scratch/quick/, to see the
whole pipeline work in about a minute.
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from replication import rundir as R
from replication.env.config import ConfigError
from replication.experiments import EXPERIMENTS, Run, plan as plan_runs
from replication.provenance import CERTIFICATES, REPO_DIR, atomic_write_json, certificate_problems, equivalent_versions, sha256_file
from replication.rundir import RunError

QUICK_DIR = Path("scratch/quick")
QUICK = {
    "episodes": 300,
    "long_episodes": 450,
    "test_episodes": 100,
    "set": {"learning_starts": 2500, "batch_size": 256, "buffer_size": 100_000, "checkpoint_every": 100, "n_worlds": 50},
}
DEFAULT_PLANS = ("paper", "pilot", "sensitivity", "archive-seeds", "recon")
"""The plans of the whole archive as published: every run data/ holds. A study still in progress
(the ``mechanism`` plan, paper/mechanism.md) is continued with ``--plan mechanism``."""
INDEX = "index.json"
"""data/index.json: run id -> sha256 of its manifest.json (verify checks both)."""
TOP_FILES = (INDEX, "certified.json")
"""The files data/ itself holds besides run folders."""


def run_config(run: Run, quick: bool):
    if quick:
        n = QUICK["long_episodes"] if run.experiment == "long" else QUICK["episodes"]
        return run.config(dict(QUICK["set"]), episodes=n)
    return run.config()


def n_test_episodes(run: Run, quick: bool) -> int:
    return QUICK["test_episodes"] if quick else run_config(run, quick).run.test_episodes


def status(run: Run, data_dir: Path, quick: bool) -> str:
    """"current", "missing", or "stale: <why>" for the run's published folder under ``data_dir``."""
    d = Path(data_dir) / run.id
    if not (d / R.MANIFEST).exists():
        return "missing"
    try:
        m = json.loads((d / R.MANIFEST).read_text())
    except (OSError, ValueError):
        return "stale: manifest unreadable"
    if not isinstance(m, dict):
        return "stale: manifest corrupt"
    if m.get("config_digest") != run_config(run, quick).digest():
        return "stale: configuration changed"
    if m.get("code_version") not in equivalent_versions():
        return "stale: code changed"
    if "test" not in m:
        return "stale: no test episodes"
    missing = [f for f in R.published_files(d) if not (d / f).exists()]
    if missing and set(missing) <= set(R.TEST_EXTRAS):
        return "incomplete: no test-phase outputs"
    if missing:
        return f"stale: missing {', '.join(missing)}"
    return "current"


def work_state(work: Path, cfg) -> str:
    """What a work folder holds for ``cfg``: "tested", "trained" (training finished, no test),
    "resumable", "fresh" (nothing), or "unusable: <why>" (another configuration or code)."""
    if not work.exists() or not any(p.name != R.LOCK for p in work.iterdir()):
        return "fresh"
    try:
        stored = json.loads((work / R.CONFIG).read_text())
    except (OSError, ValueError):
        return "unusable: no readable config.json"
    if stored != cfg.to_dict():
        return "unusable: another configuration"
    if R.is_finished(work):
        try:
            m = json.loads((work / R.MANIFEST).read_text())
        except (OSError, ValueError):
            return "unusable: manifest unreadable"
        if not isinstance(m, dict):
            return "unusable: manifest corrupt"
        if m.get("code_version") not in equivalent_versions():
            return "unusable: trained by other code"
        return "tested" if "test" in m else "trained"
    cv = R.checkpoint_code_version(work)
    if cv is not None and cv not in equivalent_versions():
        return "unusable: checkpoint of other code"
    return "resumable"


def discard(work: Path) -> None:
    """Remove a work folder that cannot give a current run, under its lock (RunError if a process
    is writing it)."""
    with R.lock(work):
        shutil.rmtree(work)


def _command(run: Run, work: Path, cfg, quick: bool, state: str) -> list[str]:
    py = [sys.executable, "-m", "replication"]
    if state == "trained":
        return py + ["test", str(work), "--episodes", str(n_test_episodes(run, quick))]
    cmd = py + ["train", run.experiment, "--seed", str(run.seed), "--episodes", str(cfg.episodes), "--out", str(work),
                "--no-progress", "--test-episodes", str(n_test_episodes(run, quick))]
    if quick:
        cmd += [a for k, v in QUICK["set"].items() for a in ("--set", f"{k}={v}")]
    if state == "resumable":
        cmd.append("--resume")
    return cmd


def _episodes_done(work: Path) -> int:
    try:
        return int(json.loads((work / R.PROGRESS).read_text())["episode"])
    except (OSError, ValueError, KeyError):
        return 0


def publish(run: Run, work: Path, data_dir: Path) -> None:
    manifest = R.publish(work, Path(data_dir) / run.id, run.exp.log)
    update_index(data_dir, run.id, manifest)


def update_index(data_dir: Path, run_id: str, manifest: dict | None = None) -> None:
    path = Path(data_dir) / INDEX
    index = json.loads(path.read_text()) if path.exists() else {}
    index[run_id] = sha256_file(Path(data_dir) / run_id / R.MANIFEST)
    atomic_write_json(path, dict(sorted(index.items())))


def plan_eta(done: dict[str, int], before: dict[str, int], total: dict[str, int], weight: dict[str, float],
             seconds: float) -> float | None:
    """Seconds left in a plan at the rate of this call so far, or None before any work is measured.

    ``done``, ``before`` and ``total``: episodes per run id now, at this call's start (resumed or
    published work, not in the rate) and in all; ``weight``: work per episode of each run
    (``Run.cost`` per episode: an episode with 5 agents, N_d = 0, costs 25/64 of one with 8, N_d = 3)."""
    def work(episodes: dict[str, int]) -> float:
        return sum(episodes.get(r, 0) * w for r, w in weight.items())

    rate = (work(done) - work(before)) / max(seconds, 1e-9)
    return (work(total) - work(done)) / rate if rate > 0 else None


def _fmt_eta(seconds: float) -> str:
    m = int(seconds // 60)
    return f"{m // 60} h {m % 60:02d} min" if m >= 60 else f"{m} min"


def replicate(jobs: int = 1, quick: bool = False, data_dir: Path = Path("data"), only=None, dry_run: bool = False,
              plans=None, scheduler: str | None = None, work_root: str | None = None) -> int:
    """Run what ``plans`` lack in ``data_dir``: locally, ``jobs`` processes at a time, or as tasks
    on a Dask cluster (``scheduler``, see replication.cluster). Default plans: DEFAULT_PLANS, or
    with ``quick`` the paper plan (in scratch/quick/data)."""
    from tqdm import tqdm

    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"--jobs must be at least 1, got {jobs}")
    if scheduler:
        from replication.cluster import check_scheduler

        check_scheduler(scheduler)
    if quick:
        data_dir = QUICK_DIR / "data"
    plans = tuple(plans or (("paper",) if quick else DEFAULT_PLANS))
    runs_dir = (QUICK_DIR if quick else Path(".")) / "runs"
    runs = [r for p in plans for r in plan_runs(p)]
    if only:
        unknown = [e for e in only if e not in EXPERIMENTS and e not in {r.id for r in runs}]
        if unknown:
            raise ConfigError(f"unknown experiment(s) or run(s) {unknown}; see `python -m replication list`")
        runs = [r for r in runs if r.experiment in only or r.id in only]
    if (REPO_DIR / CERTIFICATES).exists() and (bad := certificate_problems(REPO_DIR / CERTIFICATES)):
        raise RunError(f"{bad[0]}; without it no published run counts as current and every run would be redone: "
                       f"restore {CERTIFICATES} (e.g. from git) first")
    todo = []
    for run in runs:
        st = status(run, data_dir, quick)
        if st.startswith("incomplete") and not dry_run:  # a replay adds them (replication.evaluate)
            from replication.evaluate import add_test_outputs

            add_test_outputs(Path(data_dir) / run.id)
            update_index(data_dir, run.id)
            st = status(run, data_dir, quick)
        if st != "current" or len(runs) <= 12:
            print(f"  {run.id:<34} {st}")
        if st != "current":
            todo.append(run)
    if not todo:
        print(f"every run of {', '.join(plans)} in {data_dir}/ is current ({len(runs)} runs)")
        return 0
    print(f"{len(todo)} of {len(runs)} runs to do")
    if dry_run:
        return 0
    runs_dir.mkdir(parents=True, exist_ok=True)
    plan_lock = R.lock(runs_dir, "set of work folders (another `replicate` is running)")
    try:
        if scheduler:
            from replication.cluster import main_command, run_on_cluster

            cfgs = {r.id: run_config(r, quick) for r in todo}
            tests = {r.id: n_test_episodes(r, quick) for r in todo}
            commands = {r.id: main_command(r, cfgs[r.id], tests[r.id]) for r in todo}
            if run_on_cluster(todo, cfgs, tests, commands, Path(data_dir), scheduler, work_root):
                return 1
            return verify(data_dir)
        return _run_all(todo, jobs, quick, Path(data_dir), runs_dir, tqdm)
    finally:
        plan_lock.release()


def _run_all(todo: list[Run], jobs: int, quick: bool, data_dir: Path, runs_dir: Path, tqdm) -> int:
    cfgs = {r.id: run_config(r, quick) for r in todo}
    total = sum(c.episodes for c in cfgs.values())
    pending = list(todo)
    running: dict[str, tuple[subprocess.Popen, Path, object, Run]] = {}
    failed: list[str] = []
    published: set[str] = set()  # the runs this call published (a run stopped by a signal is not one)
    stop = {"flag": False}
    t_start = time.time()

    def on_signal(signum, frame):
        if stop["flag"]:
            tqdm.write("already stopping; waiting for the running jobs' checkpoints")
            return
        stop["flag"] = True
        names = ", ".join(running) or "nothing running"
        tqdm.write(f"stopping: saving checkpoints of {names} ...")
        for proc, *_ in running.values():
            proc.send_signal(signal.SIGTERM)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    seen = {r.id: 0 for r in todo}  # episodes done per run (never goes back)
    base = {}
    weight = {r.id: r.cost() / r.n_episodes for r in todo}
    # tqdm's own rate and time left would count resumed episodes and weigh every episode alike
    bar = tqdm(total=total, unit="ep", desc=f"replicate ({len(todo)} runs, {jobs} at once)", dynamic_ncols=True,
               bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} episodes [{elapsed}{postfix}]")
    try:
        while running or (pending and not stop["flag"]):
            while pending and len(running) < jobs and not stop["flag"]:
                run = pending.pop(0)
                work, cfg = runs_dir / run.id, cfgs[run.id]
                state = work_state(work, cfg)
                if state == "tested":
                    publish(run, work, data_dir)
                    published.add(run.id)
                    seen[run.id] = base[run.id] = cfg.episodes  # done before this call: not in the rate
                    tqdm.write(f"published {run.id} from {work}")
                    continue
                if state.startswith("unusable"):
                    try:
                        discard(work)
                    except RunError as err:
                        failed.append(run.id)
                        tqdm.write(f"FAILED {run.id}: {err}")
                        continue
                    tqdm.write(f"{work}: {state}; training it again")
                    state = "fresh"
                work.parent.mkdir(parents=True, exist_ok=True)
                logpath = runs_dir / f"{run.id}.log"
                log = open(logpath, "ab")
                proc = subprocess.Popen(_command(run, work, cfg, quick, state), stdout=log, stderr=subprocess.STDOUT,
                                        start_new_session=True)
                running[run.id] = (proc, work, log, run)
                base[run.id] = _episodes_done(work) if state == "resumable" else (cfg.episodes if state == "trained" else 0)
                what = "test episodes" if state == "trained" else ("resumed" if state == "resumable" else "started")
                tqdm.write(f"{what} {run.id} ({cfg.episodes:,} episodes; log {logpath})")
            time.sleep(0.5)
            for rid, (_, w, _, _) in running.items():
                seen[rid] = max(seen[rid], base[rid], _episodes_done(w))
            bar.n = min(sum(seen.values()), total)
            done_runs = len(published)
            left = plan_eta(seen, base, {r: c.episodes for r, c in cfgs.items()}, weight, time.time() - t_start)
            eta = "?" if left is None else _fmt_eta(left)
            bar.set_postfix_str(f"{done_runs} done, {len(running)} running, {len(pending)} queued, ETA {eta}", refresh=False)
            bar.refresh()
            for rid in [r for r, (p, *_) in running.items() if p.poll() is not None]:
                proc, work, log, run = running.pop(rid)
                log.close()
                if proc.returncode == 0 and work_state(work, cfgs[rid]) == "tested":
                    publish(run, work, data_dir)
                    published.add(rid)
                    seen[rid] = cfgs[rid].episodes
                    tqdm.write(f"finished {rid}: {data_dir / rid}")
                elif not stop["flag"]:
                    failed.append(rid)
                    tqdm.write(f"FAILED {rid} (exit {proc.returncode}); see {runs_dir / (rid + '.log')}")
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


def _run_folders(root: Path) -> tuple[list[Path], list[str]]:
    """Run folders (those holding a manifest) under ``root``, and stray entries: files other than
    TOP_FILES at the top, files in folders that are not runs, folders that hold no run."""
    runs, stray = [], []

    def walk(d: Path, top: bool) -> bool:
        if (d / R.MANIFEST).exists():
            runs.append(d)
            return True
        has_run = False
        for p in sorted(d.iterdir()):
            if p.is_dir():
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
    path = Path(data_dir) / "certified.json"
    if not path.exists() and Path(data_dir).resolve() != (REPO_DIR / "data").resolve():
        return []
    problems = certificate_problems(path)
    if problems:
        return problems
    cert = json.loads(path.read_text())
    versions, platforms = cert["code_versions"], cert["platforms"]
    for d in runs:
        try:
            m = json.loads((d / R.MANIFEST).read_text())
        except (OSError, ValueError):
            continue  # reported with the run
        if not isinstance(m, dict) or not ({"fingerprint", "certified"} & set(m)):
            continue
        stamp = m.get("certified") if isinstance(m.get("certified"), dict) else {}
        claims = {**stamp, **({"fingerprint": m["fingerprint"]} if "fingerprint" in m else {})}
        entry = versions.get(m.get("code_version"))
        if entry is None:
            problems.append(f"{path}: does not certify code version {str(m.get('code_version'))[:12]}, "
                            f"which {d / R.MANIFEST} records as certified")
        elif any(entry.get(k) != v for k, v in claims.items()):
            problems.append(f"{path}: its entry for code version {m['code_version'][:12]} disagrees with the "
                            f"certification {d / R.MANIFEST} records")
        made_on = m["numeric_platform"].get("id") if isinstance(m.get("numeric_platform"), dict) else None
        if made_on is not None and made_on not in platforms:
            problems.append(f"{path}: has no record of platform {made_on}, on which {d / R.MANIFEST} was made")
    return problems


def verify(target: Path = Path("data")) -> int:
    """Check a data folder (every run, data/index.json, data/certified.json, stray entries) or one
    run folder against the manifests' sha256. Prints one line per problem and a summary; 0 if all is well."""
    target = Path(target)
    if not target.is_dir():
        print(f"verify: {target} is not a folder", file=sys.stderr)
        return 1
    if (target / R.MANIFEST).exists():  # one run folder
        runs, stray, index = [target], [], None
    else:
        runs, stray = _run_folders(target)
        index = target / INDEX
    problems = list(stray)
    for d in runs:
        problems += R.manifest_problems(d)
    if index is not None and runs:
        try:
            recorded = json.loads(index.read_text())
        except (OSError, ValueError):
            problems.append(f"{index}: missing or unreadable (it records each run's manifest sha256)")
            recorded = None
        if recorded is not None and not (isinstance(recorded, dict) and all(
                isinstance(v, str) and len(v) == 64 for v in recorded.values())):
            problems.append(f"{index}: corrupt (not a map of run id to a manifest's sha256)")
            recorded = None
        if recorded is not None:
            ids = {str(d.relative_to(target)): d for d in runs}
            for rid, d in ids.items():
                if rid not in recorded:
                    problems.append(f"{d / R.MANIFEST}: run not in {index}")
                elif sha256_file(d / R.MANIFEST) != recorded[rid]:
                    problems.append(f"{d / R.MANIFEST}: edited (its sha256 differs from {index})")
            problems += [f"{index}: lists {rid}, which is not in {target}/" for rid in recorded if rid not in ids]
    if index is not None:
        problems += _certificate_problems(target, runs)
    checked = 0
    for d in runs:
        try:
            checked += len(json.loads((d / R.MANIFEST).read_text()).get("outputs", {}))
        except (OSError, ValueError, AttributeError):
            pass
    for line in problems:
        print(f"MISMATCH {line}")
    if not runs:
        print(f"verify: no run folders under {target}/")
        return 1
    verdict = "OK" if not problems else f"{len(problems)} problem(s)"
    print(f"verified {checked} files in {len(runs)} run(s) under {target}/: {verdict}")
    return 0 if not problems else 1
