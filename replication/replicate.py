"""``make replicate``: run every run of a plan that data/ lacks or holds stale, then check data/.

Each run trains in its own work folder under runs/<run id>/ (checkpoints live there, never in
git), plays its test episodes, and its outputs are published into data/<run id>/ with the
manifest (replication.rundir.publish). A run is current when its manifest's configuration digest
equals what this checkout's registry gives, and its code version is one this checkout reproduces
(the same, or certified by the behavioural fingerprints: replication.fingerprint).

A run whose training finished but whose test episodes did not only plays its test episodes next
time: finished training is never thrown away. Stopping (Ctrl-C or SIGTERM) tells the running jobs
to checkpoint, waits for them, and exits 130; the next call resumes them.

Whether a published run is current, what a work folder holds, data/index.json and ``verify`` are
``replication.store``'s (re-exported here).

``--quick`` runs the paper plan at reduced length (``QUICK``) into scratch/quick/, to see the
whole pipeline work in about a minute.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from replication import rundir, runfiles
from replication.cluster import check_scheduler, main_command, run_on_cluster
from replication.env.config import ConfigError
from replication.evaluate import add_test_outputs
from replication.experiments import EXPERIMENTS, Run
from replication.experiments import plan as plan_runs
from replication.procs import die_with_parent
from replication.provenance import CERTIFICATES, REPO_DIR, certificate_problems
from replication.rundir import RunError
from replication.store import discard, fmt_eta, run_status, update_index, verify, work_state

QUICK_DIR = Path("scratch/quick")
QUICK = {
    "episodes": 300,
    "long_episodes": 450,
    "test_episodes": 100,
    "set": {"learning_starts": 2500, "batch_size": 256, "buffer_size": 100_000, "checkpoint_every": 100, "n_worlds": 50},
}
DEFAULT_PLANS = ("paper", "pilot", "sensitivity", "archive-seeds", "recon", "mechanism", "ensemble", "headroom")
"""The plans of the whole archive as published: the paper's experiments, the sensitivity, mechanism
and headroom studies, and the reference ensembles of the quick reproduction check."""


def run_config(run: Run, quick: bool):
    if quick:
        n = QUICK["long_episodes"] if run.experiment == "long" else QUICK["episodes"]
        return run.config(dict(QUICK["set"]), episodes=n)
    return run.config()


def n_test_episodes(run: Run, quick: bool) -> int:
    return QUICK["test_episodes"] if quick else run_config(run, quick).run.test_episodes


def status(run: Run, data_dir: Path, quick: bool) -> str:
    """"current", "missing", or "stale: <why>" for the run's published folder under ``data_dir``
    (``store.run_status`` with the run's configuration, reduced with ``quick``)."""
    return run_status(Path(data_dir) / run.id, run_config(run, quick))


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
        return int(json.loads((work / runfiles.PROGRESS).read_text())["episode"])
    except (OSError, ValueError, KeyError):
        return 0


def publish_into(run: Run, work: Path, data_dir: Path) -> None:
    """Publish the finished, tested run in ``work`` as ``data_dir/<run id>`` and record it in index.json."""
    manifest = rundir.publish(work, Path(data_dir) / run.id, run.exp.log)
    update_index(data_dir, run.id, manifest)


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


def replicate(jobs: int = 1, quick: bool = False, data_dir: Path = Path("data"), only=None, dry_run: bool = False,
              plans=None, scheduler: str | None = None, work_root: str | None = None) -> int:
    """Run what ``plans`` lack in ``data_dir``: locally, ``jobs`` processes at a time, or as tasks
    on a Dask cluster (``scheduler``, see replication.cluster). Default plans: DEFAULT_PLANS, or
    with ``quick`` the paper plan (in scratch/quick/data)."""
    from tqdm import tqdm

    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"--jobs must be at least 1, got {jobs}")
    if scheduler:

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
    todo, states = [], {}
    for run in runs:
        st = status(run, data_dir, quick)
        if st.startswith("incomplete") and not dry_run:  # a replay adds them (replication.evaluate)

            add_test_outputs(Path(data_dir) / run.id)
            update_index(data_dir, run.id)
            st = status(run, data_dir, quick)
        if st != "current" or len(runs) <= 12:
            print(f"  {run.id:<34} {st}")
        if st != "current":
            todo.append(run)
        states[run.id] = st
    corrupt = [r for r in todo if states[r.id].startswith("corrupt")]  # hashed once, above
    if corrupt:
        print(f"{len(corrupt)} published run(s) disagree with their manifests; nothing is trained over them. Restore "
              f"them (e.g. `git checkout -- {' '.join(str(Path(data_dir) / r.id) for r in corrupt[:3])}`) or remove "
              "them to have them made again", file=sys.stderr)
        return 1
    if not todo:
        print(f"every run of {', '.join(plans)} in {data_dir}/ is current ({len(runs)} runs)")
        # current means present and made by equivalent code; the bytes are checked here, so that a
        # corrupt file stops `make replicate` before any figure is drawn from it
        return 0 if dry_run else verify(data_dir)
    print(f"{len(todo)} of {len(runs)} runs to do")
    if dry_run:
        return 0
    runs_dir.mkdir(parents=True, exist_ok=True)
    plan_lock = rundir.lock(runs_dir, "set of work folders (another `replicate` is running)")
    try:
        if scheduler:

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
                    publish_into(run, work, data_dir)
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
                                        start_new_session=True, preexec_fn=die_with_parent(os.getpid()))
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
            eta = "?" if left is None else fmt_eta(left)
            bar.set_postfix_str(f"{done_runs} done, {len(running)} running, {len(pending)} queued, ETA {eta}", refresh=False)
            bar.refresh()
            for rid in [r for r, (p, *_) in running.items() if p.poll() is not None]:
                proc, work, log, run = running.pop(rid)
                log.close()
                if proc.returncode == 0 and work_state(work, cfgs[rid]) == "tested":
                    publish_into(run, work, data_dir)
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
