"""Training runs: the loop over batches, its log, checkpoints on schedule and on a stop signal.

``prepare_run_dir`` checks and locks the folder, then gives a ``Trainer``: fresh, or restored from
the folder's checkpoint. ``Trainer.train`` plays batches (replication.learner) until the run's
episodes are done, appending the per-episode log after each batch, and finally writes the log,
the policies and the manifest (replication.rundir). A SIGINT or SIGTERM saves a checkpoint at the
end of the current batch and raises ``Interrupted``; ``--resume`` continues byte for byte.

``check_settings`` refuses, before anything is written, settings with which a run cannot train
(Adam betas outside [0, 1), a clip norm <= 0, a learning rate outside (0, 1], a batch larger than
the replay buffer, more memory than the machine has). A batch whose update rounds give non-finite
losses, or leave a network parameter non-finite, stops the run with ``Diverged``. A run that fails
before its first checkpoint removes what it wrote, so that the same command starts it again.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import torch

from replication import rundir, runfiles
from replication.actions import action_type
from replication.env.config import ConfigError
from replication.env.world import BattlefieldEnv
from replication.experiments import reproduce_line
from replication.learner import Learner
from replication.metrics import EpisodeStats, gzip_bytes
from replication.provenance import atomic_write_bytes, git_state, naming
from replication.runconfig import RunConfig
from replication.rundir import RunError


class Interrupted(Exception):
    """Training stopped on SIGINT/SIGTERM after saving a checkpoint."""


class Diverged(RunError):
    """Training stopped because its losses or parameters stopped being finite numbers."""


class Trainer:
    """One training run in ``run_dir``, locked by ``lock`` until ``train`` returns or raises."""

    def __init__(self, cfg: RunConfig, run_dir: Path, lock: rundir.RunLock | None = None):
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
        self.fresh = False
        """The run started in this process, in a folder prepared for it (prepare_run_dir): if it
        fails before its first checkpoint, the files it wrote are removed, so the same command
        can start it again."""
        self.created_folder = False
        self.nonfinite_round: int | None = None
        """The first update round whose losses were not finite numbers (None: none so far)."""
        update = self.learner.model.update

        def checked_update(*args, **kwargs):  # reads the losses the update returns; changes nothing
            out = update(*args, **kwargs)
            if self.nonfinite_round is None and not (math.isfinite(out["q_loss"]) and math.isfinite(out["p_loss"])):
                self.nonfinite_round = self.learner.updates + 1
            return out

        self.learner.model.update = checked_update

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
        finished = False
        try:
            with naming(self.dir / runfiles.PARTIAL_LOG), open(self.dir / runfiles.PARTIAL_LOG, "ab") as log:  # (its close flushes)
                last_ckpt = learner.episode
                while not learner.done:
                    first = learner.episode
                    stats = learner.run_batch()
                    self._check_finite(first)
                    log.write(stats.csv(header=self.log_bytes == 0).encode())
                    log.flush()
                    self.log_bytes = log.tell()
                    self._track_blocks(stats)
                    with naming(self.dir / runfiles.PROGRESS):
                        (self.dir / runfiles.PROGRESS).write_text(json.dumps({"episode": learner.episode}))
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
            finished = True
        except Interrupted:
            raise
        except BaseException:
            self._remove_fresh_files()
            raise
        finally:
            restore_handlers(handlers)
            if bar is not None:
                bar.close()
            if self.lock is not None:  # the trainer writes the folder no more, however train ends
                self.lock.release(done=finished)
            if self.created_folder and not finished:
                try:
                    self.dir.rmdir()  # the folder prepare_run_dir made, if the failure left it empty
                except OSError:
                    pass

    def _check_finite(self, first: int) -> None:
        """Diverged if an update round of the batch of episodes [first, learner.episode) gave
        non-finite losses, or left a network parameter non-finite."""
        model = self.learner.model
        if self.nonfinite_round is None and all(bool(torch.isfinite(p).all()) for p in (*model.actor, *model.critic)):
            return
        what = (f"the losses of update round {self.nonfinite_round:,} are not finite" if self.nonfinite_round is not None
                else "network parameters became non-finite")
        where = (f" in another folder ({self.dir} keeps the run's last checkpoint, from which it would diverge again)"
                 if rundir.has_checkpoint(self.dir) else "")
        raise Diverged(f"training diverged at episodes {first:,}-{self.learner.episode - 1:,} (one batch): {what}; "
                       f"train with other settings (e.g. a lower lr){where}")

    def _remove_fresh_files(self) -> None:
        """After a failure: the files a run started by this process wrote, if it never reached a
        checkpoint (nothing of it could be resumed), so that the same command starts it again."""
        d = self.dir
        if not self.fresh or rundir.has_checkpoint(d) or (d / runfiles.MANIFEST).exists():
            return
        try:
            rundir.remove_checkpoints(d)  # the row files of a first checkpoint that failed
            for name in (runfiles.PROGRESS, runfiles.PARTIAL_LOG, runfiles.LOG, runfiles.LOG + ".tmp", runfiles.POLICY,
                         runfiles.POLICY + ".tmp", runfiles.CONFIG):
                (d / name).unlink(missing_ok=True)
        except OSError:
            pass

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
        (d / runfiles.PROGRESS).unlink(missing_ok=True)
        atomic_write_bytes(d / runfiles.LOG, gzip_bytes((d / runfiles.PARTIAL_LOG).read_bytes()))
        rundir.write_policy(d, learner)
        rundir.write_manifest(d, self.cfg, {"train_wall_seconds": round(self.wall_seconds, 1), "updates": learner.updates,
                                       "transitions": learner.transitions, "git": self.git}, self.command,
                         reproduce=reproduce_line(self.cfg))
        (d / runfiles.PARTIAL_LOG).unlink()
        rundir.remove_checkpoints(d)

    def save_checkpoint(self) -> None:
        rundir.save_checkpoint(self.dir, self.learner, {
            "log_bytes": self.log_bytes, "block": self._block.tolist(), "latest_block": self.latest_block,
            "wall_seconds": self.prior_seconds + (time.time() - getattr(self, "_t_start", time.time())), "git": self.git,
        })

    def load_checkpoint(self) -> None:
        meta = rundir.load_checkpoint(self.dir, self.learner)
        where = rundir.checkpoint_meta_path(self.dir)
        try:
            self.log_bytes = meta["log_bytes"]
            if isinstance(self.log_bytes, bool) or not isinstance(self.log_bytes, int) or self.log_bytes < 0:
                raise ValueError(f"log_bytes {self.log_bytes!r}")
            self._block = np.array(meta["block"], dtype=np.int64).reshape(3)
            self.latest_block = meta["latest_block"]
            self.prior_seconds = float(meta.get("wall_seconds", 0.0))
        except (KeyError, TypeError, ValueError) as err:
            raise rundir.RunFileError(f"{where}: corrupt checkpoint ({type(err).__name__}: {err})") from None
        self.git = meta.get("git", self.git)
        log = self.dir / runfiles.PARTIAL_LOG
        if not log.exists() or log.stat().st_size < self.log_bytes:
            raise rundir.RunFileError(f"{log} is shorter than the checkpoint records ({self.log_bytes} bytes); the run cannot resume")
        rows = _lines(log, self.log_bytes) - 1 if self.log_bytes else 0  # below the header, one row per episode
        if rows != self.learner.episode:
            raise rundir.RunFileError(f"{where}: disagrees with {log} (the first {self.log_bytes:,} bytes hold "
                                 f"{max(rows, 0):,} complete rows, the checkpoint is at episode {self.learner.episode:,}); "
                                 "the run cannot resume")
        with open(log, "r+b") as f:
            f.truncate(self.log_bytes)


def _lines(path: Path, n_bytes: int) -> int:
    """Complete lines in the first ``n_bytes`` bytes of a file (-1 if they end inside a line)."""
    count, left, last = 0, n_bytes, b"\n"
    with open(path, "rb") as f:
        while left:
            chunk = f.read(min(left, 1 << 22))
            if not chunk:
                return -1
            count, left = count + chunk.count(b"\n"), left - len(chunk)
            last = chunk[-1:]
    return count if last == b"\n" else -1


def machine_memory() -> int | None:
    """Bytes of memory this process may use: the physical memory, or the cgroup's limit if lower
    (None where neither can be read)."""
    sizes = []
    try:
        sizes.append(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        pass
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            sizes.append(int(Path(path).read_text().strip()))
        except (OSError, ValueError):
            pass
    return min(sizes) if sizes else None


def memory_need(cfg: RunConfig, n_agents: int, obs_pad: int, act_dim: int) -> dict[str, int]:
    """Estimated bytes a training run needs, by part: the full replay buffer, the networks (with
    targets, Adam moments and the copies a checkpoint makes) and an update round's temporaries."""
    m, n, d, a, h, b = cfg.maddpg, n_agents, obs_pad, act_dim, cfg.maddpg.hidden, cfg.maddpg.batch_size
    T = cfg.scenario.episode_len
    rows = m.buffer_size // T
    actor = n * (d * h + h * h + h * a + 2 * h + a)
    critic = n * (n * (d + a) * h + h * h + 3 * h + 1)
    return {
        "replay buffer": 4 * rows * ((T + 1) * n * d + T * n * a + T * n + T),
        "networks": 4 * 8 * (actor + critic),
        "update": 4 * (6 * n * n * b * (d + a) + 10 * n * n * b * h + 3 * n * n * b * a),
        "worlds": 4 * 16 * min(cfg.run.n_worlds, cfg.episodes) * n * max(d, n),
    }


def check_settings(cfg: RunConfig) -> None:
    """What a configuration must satisfy beyond its own checks (replication.runconfig) for a run to
    train: Adam's betas in [0, 1), a positive gradient clip norm, a learning rate in (0, 1], one
    batch of episodes fitting in the replay buffer, and a memory need within this machine's.
    ConfigError (one line) otherwise; called before anything is written."""

    m = cfg.maddpg
    for key in ("adam_beta1", "adam_beta2"):
        if not 0 <= getattr(m, key) < 1:
            raise ConfigError(f"{key} must be in [0, 1), got {getattr(m, key)}")
    if not m.grad_clip > 0:
        raise ConfigError(f"grad_clip must be > 0 (the norm each gradient is clipped to), got {m.grad_clip}")
    if not 0 < m.lr <= 1:
        raise ConfigError(f"lr must be in (0, 1], got {m.lr}")
    for key in ("actor_reg", "gaussian_std"):
        if not getattr(m, key) >= 0:
            raise ConfigError(f"{key} must be >= 0, got {getattr(m, key)}")
    T, batch = cfg.scenario.episode_len, min(cfg.run.n_worlds, cfg.episodes)
    if m.buffer_size // T < batch:
        raise ConfigError(f"buffer_size ({m.buffer_size:,}) holds {m.buffer_size // T:,} episodes of {T} steps, fewer than "
                          f"the {batch:,} episodes of one batch (n_worlds); give buffer_size >= {batch * T:,}")
    have = machine_memory()
    act_dim = action_type(m.action_type).dim
    n = cfg.scenario.n_agents
    for exact in (False, True):  # a lower bound first: a huge scene is refused before it is built
        if exact:
            probe = BattlefieldEnv(cfg.scenario, n_worlds=1, seed=None)
            n, d = probe.n_agents, probe.obs_pad
        else:
            d = 1
        need = memory_need(cfg, n, d, act_dim)
        total = sum(need.values()) + (1 << 29)  # and the interpreter with its libraries
        if have is not None and total > have:
            parts = ", ".join(f"{k} {v / 2**30:.1f}" for k, v in need.items())
            raise ConfigError(f"the run needs about {total / 2**30:.1f} GiB of memory ({parts} GiB), more than this "
                              f"machine's {have / 2**30:.1f} GiB; lower buffer_size, hidden, batch_size or n_worlds")


def prepare_run_dir(cfg: RunConfig, run_dir: Path, resume: bool) -> Trainer:
    """Lock the folder, check it, then build a Trainer: fresh, or restored from its checkpoint.
    The checks run under the lock, so no other writer can change the folder between them; if one
    fails, nothing is left behind but what was there."""
    d = Path(run_dir)
    check_settings(cfg)
    if d.exists() and not d.is_dir():
        raise RunError(f"--out {d} is a file, not a folder")
    created = not d.exists()
    lock = rundir.lock(d)
    try:
        if rundir.is_finished(d):
            if not rundir.is_tested(d):
                raise RunError(f"{d} holds a finished run whose test episodes were not played; its training is kept: "
                               f"play them with `python -m replication test {d}`")
            raise RunError(f"{d} holds a finished run with its test episodes; nothing to "
                           f"{'resume' if resume else 'train'} there: choose another --out")
        if resume and not (d / runfiles.CONFIG).exists() and not any(p.name != runfiles.LOCK for p in d.iterdir()):
            # S01: stopped before the run began (e.g. Ctrl-C while the libraries loaded): the same command starts it
            print(f"--resume: {d} holds no run yet; training starts at episode 0", file=sys.stderr)
            resume = False
        if resume:
            if not (d / runfiles.CONFIG).exists():
                raise RunError(f"--resume: {d} holds no run to resume")
            stored = rundir.read_json(d / runfiles.CONFIG, "run configuration")
            if stored != cfg.to_dict():
                raise RunError(f"--resume: {d} holds a run with another configuration (see {d / runfiles.CONFIG}); "
                               "give the same experiment, seed, --episodes and --set")
            rundir.refuse_stray_files(d)  # before training, not at its end
            trainer = Trainer(cfg, d, lock)
            if rundir.has_checkpoint(d):
                trainer.load_checkpoint()
            else:
                if (d / runfiles.PARTIAL_LOG).exists():
                    print(f"{d}: stopped before its first checkpoint; training starts again from episode 0",
                          file=sys.stderr)
                (d / runfiles.PARTIAL_LOG).unlink(missing_ok=True)
            return trainer
        found = (lock.previous or b"").strip()
        foreign_lock = bool(found) and not found.isdigit()  # a .lock that a killed run left holds its pid
        if foreign_lock or any(p.name != runfiles.LOCK for p in d.iterdir()):
            if rundir.has_checkpoint(d) or (d / runfiles.CONFIG).exists():
                raise RunError(f"{d} holds an unfinished run; add --resume to continue it, or choose another --out")
            raise RunError(f"{d} is not empty; choose an empty or new --out folder")
        trainer = Trainer(cfg, d, lock)
        rundir.write_config(d, cfg)
        trainer.fresh, trainer.created_folder = True, created
        return trainer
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
