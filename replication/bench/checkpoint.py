"""``python -m replication.bench checkpoint``: how long a checkpoint of a full replay buffer takes.

A main-setting learner gets a full buffer (1e6 transitions, 1.46 GB, every page written). Timed,
medians over repeats, in one process:
- whole: every row written, hashed from memory and fsynced, as a checkpoint that starts from nothing (and as
  every checkpoint did before row files: the buffer saved whole each time, then read back to hash);
- periodic: the checkpoint 10,000 episodes after the previous one (a quarter of the rows);
- stop: a checkpoint 100 episodes after the previous one (Ctrl-C soon after a checkpoint).
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from pathlib import Path

from replication.provenance import sha256_file


def _learner(small: bool):
    from replication.experiments import resolve
    from replication.learner import Learner

    sets = {"buffer_size": 50_000, "learning_starts": 1000} if small else {}
    learner = Learner(resolve("main", 0, 100_000, sets))
    buf = learner.buffer
    for a in ("obs", "act", "rew", "done"):
        getattr(buf, a)[:] = 1.0  # commit every page
    buf.high_water, buf.n_full, buf.start = buf.n_rows, buf.n_rows, 0
    return learner


def _whole_format1(learner, folder: Path) -> None:
    """The former checkpoint of the buffer: every array saved, read back to hash, fsynced."""
    import os

    import numpy as np


    for key, arr in learner.buffer.state_dict().items():
        path = folder / f"buffer.{key}.npy"
        np.save(path, np.ascontiguousarray(arr), allow_pickle=False)
        sha256_file(path)
        with open(path, "rb") as f:
            os.fsync(f.fileno())


def bench_checkpoint(repeats: int = 3, small: bool = False) -> dict:
    from replication import rundir

    learner = _learner(small)
    n_rows = learner.buffer.n_rows
    times: dict[str, list[float]] = {"whole_format1": [], "whole": [], "periodic": [], "stop": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            d = Path(tmp) / "run"
            shutil.rmtree(d, ignore_errors=True)
            d.mkdir()
            t0 = time.perf_counter()
            _whole_format1(learner, d)
            times["whole_format1"].append(time.perf_counter() - t0)
            for p in d.iterdir():
                p.unlink()
            learner.episode = 4 * n_rows
            t0 = time.perf_counter()
            rundir.save_checkpoint(d, learner, {})
            times["whole"].append(time.perf_counter() - t0)
            learner.episode += n_rows // 4
            t0 = time.perf_counter()
            rundir.save_checkpoint(d, learner, {})
            times["periodic"].append(time.perf_counter() - t0)
            learner.episode += 100
            t0 = time.perf_counter()
            rundir.save_checkpoint(d, learner, {})
            times["stop"].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"benchmark": "checkpoint", "buffer_rows": n_rows,
            "buffer_mb": sum(getattr(learner.buffer, a).nbytes for a in ("obs", "act", "rew", "done")) / 2**20,
            "seconds": med, "repeats": repeats}


def print_checkpoint(res: dict) -> None:
    s = res["seconds"]
    print(f"checkpoint of a full replay buffer ({res['buffer_rows']:,} episodes, {res['buffer_mb']:,.0f} MiB), "
          f"median of {res['repeats']}:")
    print(f"  whole buffer, saved then read back to hash (before row files) {s['whole_format1']:7.2f} s")
    print(f"  whole buffer, hashed from memory (first checkpoint)         {s['whole']:7.2f} s")
    print(f"  a quarter of the buffer later (10,000 episodes at full size) {s['periodic']:7.2f} s")
    print(f"  100 episodes after the last checkpoint (a stop)              {s['stop']:7.2f} s")
