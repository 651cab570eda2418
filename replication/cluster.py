"""The plan on a Dask cluster: each run is one task; its files come back and are published here.

``replicate --scheduler ADDRESS`` sends the runs that data/ lacks to a running Dask scheduler
(``dask scheduler`` on one machine, ``dask worker ADDRESS --nthreads 1`` on each worker);
``--scheduler local:N`` starts a LocalCluster of N worker processes on this machine;
``--scheduler slurm:N`` or ``pbs:N`` asks dask-jobqueue for N one-core jobs (SLURMCluster,
PBSCluster; their queue, account and memory come from the usual dask-jobqueue configuration,
~/.config/dask/jobqueue.yaml).

A task trains its run in a work folder on its worker (under ``work_root`` if given, else a
temporary folder), plays its test episodes, and returns the files a published run holds with
their sha256. This process checks every digest against the run's manifest and publishes the run
into data/ atomically, so no shared filesystem is needed. A task whose worker dies is run again by
the scheduler: with a shared ``work_root`` it resumes from the run's last checkpoint, otherwise it
starts over; either gives the same bytes (tests/test_cluster.py).
"""

from __future__ import annotations

import hashlib
import shutil
import sys
import tempfile
import time
from pathlib import Path

from replication import runfiles
from replication.env.config import ConfigError
from replication.provenance import equivalent_versions


def run_task(run_id: str, cfg_dict: dict, test_episodes: int, log: str, command: list[str],
             work_root: str | None = None) -> dict:
    """On a worker: train (or resume, or only test) one run; return its published files."""
    from replication import rundir
    from replication.evaluate import test_run
    from replication.runconfig import RunConfig
    from replication.store import discard, work_state
    from replication.train import prepare_run_dir

    cfg = RunConfig.from_dict(cfg_dict)
    temporary = work_root is None
    root = Path(tempfile.mkdtemp(prefix="replication-")) if temporary else Path(work_root)
    work = root / run_id
    try:
        state = work_state(work, cfg)
        if state.startswith("unusable"):
            discard(work)
            state = "fresh"
        if state in ("fresh", "resumable"):
            trainer = prepare_run_dir(cfg, work, resume=state == "resumable")
            trainer.command = command
            trainer.train(progress=False)
        if state != "tested":
            test_run(work, test_episodes)
        stage = work.with_name(work.name + ".publish")
        shutil.rmtree(stage, ignore_errors=True)
        rundir.publish(work, stage, log)
        files = {p.name: p.read_bytes() for p in sorted(stage.iterdir())}
        shutil.rmtree(stage)
        return {"run": run_id, "files": files, "sha256": {n: hashlib.sha256(b).hexdigest() for n, b in files.items()}}
    finally:
        if temporary:
            shutil.rmtree(root, ignore_errors=True)


def receive(result: dict, data_dir: Path, config_digest: str | None = None) -> None:
    """Check a task's files against their digests and the manifest, and the run against the one
    asked for (configuration digest, a code version this checkout reproduces); then publish them
    into data_dir/<run id>/ (built beside it, then renamed)."""
    import json

    from replication import rundir
    from replication.store import update_index

    files, digests = result["files"], result["sha256"]
    for name, data in files.items():
        if hashlib.sha256(data).hexdigest() != digests[name]:
            raise ConfigError(f"{result['run']}/{name}: damaged in transfer (sha256 differs)")
    manifest = json.loads(files[runfiles.MANIFEST])
    if config_digest is not None and manifest.get("config_digest") != config_digest:
        raise ConfigError(f"{result['run']}: the worker ran another configuration")
    if manifest.get("code_version") not in equivalent_versions():
        raise ConfigError(f"{result['run']}: made by code version {str(manifest.get('code_version'))[:12]}, which this "
                          "checkout does not reproduce (do the workers run the same checkout?)")
    for name, rec in manifest["outputs"].items():
        if name not in files or digests[name] != rec["sha256"]:
            raise ConfigError(f"{result['run']}/{name}: does not match the run's manifest")
    dest = Path(data_dir) / result["run"]
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name, data in files.items():
        (tmp / name).write_bytes(data)
    rundir.replace_folder(tmp, dest)
    update_index(data_dir, result["run"])


SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")
"""Address schemes of distributed's communication backends."""


def check_scheduler(scheduler: str) -> tuple[str, int | None]:
    """("local" / "slurm" / "pbs", N) or ("address", None) for a well-formed ``--scheduler``;
    ConfigError (one line) otherwise. Nothing is contacted."""
    kind, _, n = scheduler.partition(":")
    if kind in ("local", "slurm", "pbs"):
        try:
            workers = int(n)
        except ValueError:
            raise ConfigError(f"--scheduler {scheduler}: expected {kind}:N with N workers") from None
        if workers < 1:
            raise ConfigError(f"--scheduler {scheduler}: N must be at least 1")
        return kind, workers
    scheme, sep, location = scheduler.rpartition("://")
    host, colon, port = location.rpartition(":")
    bad_port = colon and not location.endswith("]") and not (host and port.isdigit())  # "[::1]" has no port
    if sep and scheme not in SCHEMES or not location or bad_port:
        raise ConfigError(f"--scheduler {scheduler}: expected a scheduler address (tcp://HOST:PORT, HOST:PORT), "
                          "local:N, slurm:N or pbs:N")
    return "address", None


def connect(scheduler: str):
    """A distributed.Client for ``ADDRESS``, ``local:N``, ``slurm:N`` or ``pbs:N``; returns (client, cluster)."""
    kind, workers = check_scheduler(scheduler)
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError(f"--scheduler {scheduler}: needs the distributed package (pip install distributed)") from None

    if kind in ("local", "slurm", "pbs"):
        if kind == "local":
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        else:
            try:
                import dask_jobqueue
            except ImportError:
                raise ConfigError(f"--scheduler {scheduler}: needs the dask-jobqueue package") from None

            cls = dask_jobqueue.SLURMCluster if kind == "slurm" else dask_jobqueue.PBSCluster
            cluster = cls(cores=1, processes=1)
            cluster.scale(workers)
        return Client(cluster), cluster
    try:
        return Client(scheduler), None
    except (OSError, ValueError, TimeoutError) as err:
        raise ConfigError(f"--scheduler {scheduler}: cannot connect ({type(err).__name__}: {err})") from None


def run_on_cluster(todo, cfgs: dict, tests: dict, commands: dict, data_dir: Path, scheduler: str,
                   work_root: str | None = None, retries: int = 2) -> int:
    """Submit every run of ``todo`` as a task, publish each as it returns; 0 if all succeeded."""
    from distributed import as_completed
    from tqdm import tqdm

    from replication.store import fmt_eta

    client, cluster = connect(scheduler)
    try:
        futures = {}
        for run in todo:  # the order of the plan; pure=False: every call is a fresh task
            fut = client.submit(run_task, run.id, cfgs[run.id].to_dict(), tests[run.id], run.exp.log, commands[run.id],
                                work_root, key=f"run-{run.id.replace('/', '-')}", retries=retries, pure=False)
            futures[fut] = run
        t0, failed = time.time(), []
        bar = tqdm(total=len(todo), unit="run", desc=f"replicate on {scheduler}", dynamic_ncols=True)
        for fut in as_completed(futures):
            run = futures[fut]
            try:
                receive(fut.result(), data_dir, cfgs[run.id].digest())
                tqdm.write(f"finished {run.id}: {data_dir / run.id}")
            except Exception as err:  # a failed task is reported; the others go on
                failed.append(run.id)
                tqdm.write(f"FAILED {run.id}: {type(err).__name__}: {err}")
            bar.update(1)
            done = bar.n
            running = sum(len(v) for v in client.processing().values())
            eta = (time.time() - t0) / done * (len(todo) - done)
            bar.set_postfix_str(f"{done} done, {running} running, {len(todo) - done - running} queued, "
                                f"ETA {fmt_eta(eta)}", refresh=True)
        bar.close()
        return 1 if failed else 0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def main_command(run, cfg, test_episodes: int) -> list[str]:
    """The command that makes the run again, as recorded in its manifest."""
    from replication.experiments import overrides_of

    return [Path(sys.executable).name, "-m", "replication", "train", run.experiment, "--seed", str(run.seed),
            "--episodes", str(cfg.episodes), "--test-episodes", str(test_episodes),
            *[a for k, v in overrides_of(cfg).items() for a in ("--set", f"{k}={v}")]]
