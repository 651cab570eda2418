"""The plan on a Dask cluster: the same bytes as the local runner, even when a worker dies."""

import os
import signal
import time
from pathlib import Path

import pytest
from conftest import ENV

from replication import replicate as RP
from replication import rundir, runfiles
from replication.experiments import plan

pytestmark = pytest.mark.slow


def result_files(data: Path, run_id: str) -> dict[str, bytes]:
    """A published run's files except the manifest (which records times and machines)."""
    return {p.name: p.read_bytes() for p in (data / run_id).iterdir() if p.name != runfiles.MANIFEST}


def test_a_local_cluster_gives_the_local_runners_bytes(quick_data, tmp_path, monkeypatch):
    for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        monkeypatch.setenv(k, ENV[k])
    monkeypatch.chdir(tmp_path)
    assert RP.replicate(quick=True, scheduler="local:2") == 0
    data = tmp_path / "scratch" / "quick" / "data"
    for run in plan("paper"):
        assert result_files(data, run.id) == result_files(quick_data, run.id), run.id
    assert RP.replicate(quick=True, scheduler="local:2") == 0  # now current: nothing is sent


@pytest.mark.parametrize("shared", [True, False], ids=["shared work folder: resumes", "worker-local folder: starts over"])
def test_a_worker_killed_in_the_middle_of_a_task_still_gives_the_same_bytes(quick_data, tmp_path, monkeypatch, shared):
    from distributed import Client, LocalCluster

    from replication.cluster import main_command, receive, run_task

    for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        monkeypatch.setenv(k, ENV[k])
    run = next(r for r in plan("paper") if r.experiment == "sweep-nd1")
    cfg = RP.run_config(run, quick=True)
    work = tmp_path / "work"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        fut = client.submit(run_task, run.id, cfg.to_dict(), RP.n_test_episodes(run, True), run.exp.log,
                            main_command(run, cfg, RP.n_test_episodes(run, True)), str(work) if shared else None,
                            pure=False, retries=1)
        pids = client.run(os.getpid)
        deadline = time.time() + 120
        victim = None
        while victim is None and time.time() < deadline:  # the worker running the task, once past a checkpoint
            busy = [addr for addr, keys in client.processing().items() if fut.key in keys]
            if busy and (not shared or rundir.has_checkpoint(work / run.id)):
                victim = pids[busy[0]]
            time.sleep(0.05)
        assert victim is not None, "the task never started"
        if shared:
            assert RP.QUICK["set"]["checkpoint_every"] < cfg.episodes
        os.kill(victim, signal.SIGKILL)
        result = fut.result(timeout=300)
    data = tmp_path / "data"
    receive(result, data)
    assert result_files(data, run.id) == result_files(quick_data, run.id)
    assert rundir.manifest_problems(data / run.id) == []


def test_received_files_must_be_the_run_asked_for(quick_data, tmp_path):
    import hashlib

    from replication.cluster import receive

    run_id = "sweep-nd0"
    files = {p.name: p.read_bytes() for p in (quick_data / run_id).iterdir()}
    result = {"run": run_id, "files": files, "sha256": {n: hashlib.sha256(b).hexdigest() for n, b in files.items()}}
    with pytest.raises(Exception, match="another configuration"):
        receive(result, tmp_path / "data", config_digest="0" * 64)
    damaged = {**result, "files": {**files, runfiles.TEST_STATS: b"{}"}}
    with pytest.raises(Exception, match="damaged in transfer"):
        receive(damaged, tmp_path / "data")
    assert not (tmp_path / "data" / run_id).exists()
    receive(result, tmp_path / "data")
    assert result_files(tmp_path / "data", run_id) == result_files(quick_data, run_id)
