"""Training runs: the loop over batches, its log, checkpoints on schedule and on a stop signal.

``prepare_run_dir`` checks and locks the folder, then gives a ``Trainer``: fresh, or restored from
the folder's checkpoint. ``Trainer.train`` plays batches (replication.learner) until the run's
episodes are done, appending the per-episode log after each batch, and finally writes the log,
the policies and the manifest (replication.rundir). A SIGINT or SIGTERM saves a checkpoint at the
end of the current batch and raises ``Interrupted``; ``--resume`` continues byte for byte.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from replication import rundir as R
from replication.learner import Learner
from replication.metrics import EpisodeStats, gzip_bytes
from replication.provenance import atomic_write_bytes, git_state
from replication.rundir import RunError
from replication.runconfig import RunConfig


class Interrupted(Exception):
    """Training stopped on SIGINT/SIGTERM after saving a checkpoint."""


class Trainer:
    """One training run in ``run_dir``, locked by ``lock`` until ``train`` returns or raises."""

    def __init__(self, cfg: RunConfig, run_dir: Path, lock: R.RunLock | None = None):
        self.cfg, self.dir, self.lock = cfg, Path(run_dir), lock
        self.learner = Learner(cfg)
        self.log_bytes = 0
        self.latest_block: dict[str, int] | None = None
        self._block = np.zeros(3, dtype=np.int64)
        self.stop_requested = False
        self.prior_seconds = 0.0
        self.command: list[str] | None = None
        """The command the manifest records (default: this process's command line)."""
        self.git = git_state()  # of the checkout the run started from (kept across resumes)

    @property
    def episode(self) -> int:
        return self.learner.episode

    def train(self, progress: bool = True) -> None:
        """Train to ``cfg.episodes``, checkpointing every ``checkpoint_every`` episodes and on a
        stop signal; then write the log, the policies and the manifest."""
        cfg, learner = self.cfg, self.learner
        t0 = self._t_start = time.time()
        bar = _progress(cfg, learner.episode) if progress else None
        handlers = install_stop_handlers(self)
        try:
            with open(self.dir / R.PARTIAL_LOG, "ab") as log:
                last_ckpt = learner.episode
                while not learner.done:
                    stats = learner.run_batch()
                    log.write(stats.csv(header=self.log_bytes == 0).encode())
                    log.flush()
                    self.log_bytes = log.tell()
                    self._track_blocks(stats)
                    (self.dir / R.PROGRESS).write_text(json.dumps({"episode": learner.episode}))
                    if bar is not None:
                        bar.update(stats.env.n_worlds)
                        if self.latest_block:
                            bar.set_postfix(self.latest_block, refresh=False)
                    if not learner.done and (self.stop_requested or learner.episode - last_ckpt >= cfg.run.checkpoint_every):
                        os.fsync(log.fileno())
                        if self.stop_requested:
                            print(f"stopping: saving checkpoint of {cfg.experiment} seed {cfg.seed} at episode "
                                  f"{learner.episode:,} ...", file=sys.stderr, flush=True)
                        self.save_checkpoint()
                        last_ckpt = learner.episode
                        if self.stop_requested:
                            raise Interrupted(f"stopped at episode {learner.episode:,} of {cfg.episodes:,}; checkpoint saved")
            self.wall_seconds = self.prior_seconds + time.time() - t0
            self.finish()
        finally:
            restore_handlers(handlers)
            if bar is not None:
                bar.close()
            if self.lock is not None:  # the trainer writes the folder no more, however train ends
                self.lock.release()

    def _track_blocks(self, stats: EpisodeStats) -> None:
        """Latest complete 1,000-episode sums of T, Ta, Tr, for the progress bar."""
        for k, e in enumerate(range(stats.first, stats.first + stats.env.n_worlds)):
            self._block += stats.counts[:, k]
            if (e + 1) % 1000 == 0:
                self.latest_block = {"T": int(self._block[0]), "Ta": int(self._block[1]), "Tr": int(self._block[2])}
                self._block[:] = 0

    def finish(self) -> None:
        """Write the log, the policies and the manifest; remove the work files (not the lock)."""
        d, learner = self.dir, self.learner
        (d / R.PROGRESS).unlink(missing_ok=True)
        atomic_write_bytes(d / R.LOG, gzip_bytes((d / R.PARTIAL_LOG).read_bytes()))
        R.save_policy(d, learner)
        R.write_manifest(d, self.cfg, {"train_wall_seconds": round(self.wall_seconds, 1), "updates": learner.updates,
                                       "transitions": learner.transitions, "git": self.git}, self.command)
        (d / R.PARTIAL_LOG).unlink()
        R.remove_checkpoints(d)

    def save_checkpoint(self) -> None:
        R.save_checkpoint(self.dir, self.learner, {
            "log_bytes": self.log_bytes, "block": self._block.tolist(), "latest_block": self.latest_block,
            "wall_seconds": self.prior_seconds + (time.time() - getattr(self, "_t_start", time.time())), "git": self.git,
        })

    def load_checkpoint(self) -> None:
        meta = R.load_checkpoint(self.dir, self.learner)
        self.log_bytes = meta["log_bytes"]
        self._block = np.array(meta["block"], dtype=np.int64)
        self.latest_block = meta["latest_block"]
        self.prior_seconds = float(meta.get("wall_seconds", 0.0))
        self.git = meta.get("git", self.git)
        log = self.dir / R.PARTIAL_LOG
        if not log.exists() or log.stat().st_size < self.log_bytes:
            raise R.RunFileError(f"{log} is shorter than the checkpoint records ({self.log_bytes} bytes); the run cannot resume")
        with open(log, "r+b") as f:
            f.truncate(self.log_bytes)


def prepare_run_dir(cfg: RunConfig, run_dir: Path, resume: bool) -> Trainer:
    """Lock the folder, check it, then build a Trainer: fresh, or restored from its checkpoint.
    The checks run under the lock, so no other writer can change the folder between them; if one
    fails, nothing is left behind but what was there."""
    d = Path(run_dir)
    if d.exists() and not d.is_dir():
        raise RunError(f"--out {d} is a file, not a folder")
    created = not d.exists()
    lock = R.lock(d)
    try:
        if R.is_finished(d):
            raise RunError(f"{d} holds a finished run ({R.MANIFEST} exists); choose another --out or delete it")
        if resume:
            if not (d / R.CONFIG).exists():
                raise RunError(f"--resume: {d} holds no run to resume")
            stored = R.read_json(d / R.CONFIG, "run configuration")
            if stored != cfg.to_dict():
                raise RunError(f"--resume: {d} holds a run with another configuration (see {d / R.CONFIG}); "
                               "give the same experiment, seed, --episodes and --set")
            trainer = Trainer(cfg, d, lock)
            if R.has_checkpoint(d):
                trainer.load_checkpoint()
            else:
                if (d / R.PARTIAL_LOG).exists():
                    print(f"{d}: stopped before its first checkpoint; training starts again from episode 0",
                          file=sys.stderr)
                (d / R.PARTIAL_LOG).unlink(missing_ok=True)
            return trainer
        if any(p.name != R.LOCK for p in d.iterdir()):
            if R.has_checkpoint(d) or (d / R.CONFIG).exists():
                raise RunError(f"{d} holds an unfinished run; add --resume to continue it, or choose another --out")
            raise RunError(f"{d} is not empty; choose an empty or new --out folder")
        R.write_config(d, cfg)
        return Trainer(cfg, d, lock)
    except BaseException:
        lock.release()
        if created:
            try:
                d.rmdir()  # the folder this call made, if nothing else is in it
            except OSError:
                pass
        raise


def _progress(cfg: RunConfig, start: int):
    from tqdm import tqdm

    return tqdm(total=cfg.episodes, initial=start, unit="ep", desc=f"{cfg.experiment} seed {cfg.seed}",
                dynamic_ncols=True, mininterval=1.0, smoothing=0.05)


def install_stop_handlers(owner) -> dict:
    """SIGINT/SIGTERM set ``owner.stop_requested``; a second signal is ignored with a note (the
    first one's checkpoint is being written)."""
    def handler(signum, frame):
        if owner.stop_requested:
            print("already stopping; please wait for the checkpoint", file=sys.stderr, flush=True)
            return
        owner.stop_requested = True

    try:
        return {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread
        return {}


def restore_handlers(handlers) -> None:
    for s, h in handlers.items():
        signal.signal(s, h)
