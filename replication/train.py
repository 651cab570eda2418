"""Training runs: the MADDPG loop over parallel worlds, logs, checkpoints, exact resume.

A run folder holds, while training:
    config.json               the full RunConfig
    episodes.partial.csv      per-episode log, appended after every batch of parallel episodes
    checkpoint/               the last checkpoint (model + optimizer, replay buffer, RNG states,
                              counters, log length); written as checkpoint.tmp/ and renamed
and when finished:
    episodes.csv.gz           the per-episode log (columns: see ``EpisodeStats.columns``)
    policy.safetensors        the final actors (``replication.load_policy``)
    manifest.json             provenance and sha256 of every output; written last

Episodes are numbered in the order they start; a batch of ``n_worlds`` episodes starts together
and is played step by step in parallel. After each vector step the E new transitions enter the
shared replay buffer, and one update round of all agents happens for every ``update_every``
transitions once the buffer holds ``learning_starts`` (openai/maddpg's ratio, whatever E).

Randomness: one ``np.random.SeedSequence(seed)`` spawns the streams for start states, exploration
and target noise (a torch Generator), replay sampling, network initialization and test episodes.
Checkpoints fall on batch boundaries and save every stream, so a resumed run equals an
uninterrupted one byte for byte (tests/test_train.py).
"""

from __future__ import annotations

import gzip
import json
import os
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from replication.buffer import EpisodeReplayBuffer
from replication.env.rewards import TERMS
from replication.env.world import BattlefieldEnv, relaxed_to_u
from replication.experiments import RunConfig
from replication.maddpg import MADDPG, retain_freed_memory
from replication.provenance import atomic_write_bytes, atomic_write_json, code_version, environment, git_state, sha256_file

CONFIG, PARTIAL_LOG, LOG, POLICY, MANIFEST = "config.json", "episodes.partial.csv", "episodes.csv.gz", "policy.safetensors", "manifest.json"
CKPT, CKPT_TMP, CKPT_OLD = "checkpoint", "checkpoint.tmp", "checkpoint.old"
PROGRESS = "progress.json"  # episodes done so far, for `replicate`'s progress bar
CKPT_FORMAT = 1
THREADS = 1


class RunError(Exception):
    """A run cannot start or continue (bad folder, incompatible or corrupt checkpoint)."""


class Interrupted(Exception):
    """Training stopped on SIGINT/SIGTERM after saving a checkpoint."""


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    names = ("env", "noise", "replay", "init", "test")
    return dict(zip(names, np.random.SeedSequence(seed).spawn(len(names))))


def _int_seed(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


# Which roles each reward term applies to (see replication.env.rewards)
TERM_ROLES = {
    "defender": ("commander", "guardian"),
    "attacker": ("attacker",),
    "deceiver": ("deceiver",),
    "attacking": ("attacker", "deceiver"),
}


class EpisodeStats:
    """Per-episode sums over the steps of a batch of E parallel episodes.

    Columns: episode; return/<agent>; term/<role>/<term> (the term summed over the steps and over
    the agents of that role); T, Ta, Tr; contacts/<agent>; lured (share of defender-steps whose
    nearest attacking agent is a deceiver); deceiver_distance (mean distance of a deceiver to its
    nearest defender, over deceivers and steps; empty without deceivers).
    """

    def __init__(self, env: BattlefieldEnv, first_episode: int):
        E, N = env.n_worlds, env.n_agents
        self.env, self.first = env, first_episode
        self.returns = np.zeros((E, N))
        self.terms = np.zeros((len(TERMS), E, N))
        self.counts = np.zeros((3, E), dtype=np.int64)
        self.contacts = np.zeros((E, N), dtype=np.int64)
        self.lured = np.zeros(E)
        self.dec_dist = np.zeros(E)
        self.steps = 0
        roles = np.array(env.roles)
        inactive = {"evade": ("deceiver/gauss_quadratic", "deceiver/attacker_distance"),
                    "deception": ("deceiver/evade_distance",)}[env.cfg.deceiver_reward]
        self.term_cols = []  # (column, term index, agent mask)
        for k, term in enumerate(TERMS):
            if term in inactive:
                continue
            for role in TERM_ROLES[term.split("/")[0]]:
                mask = roles == role
                if mask.any():
                    self.term_cols.append((f"term/{role}/{term.split('/')[1]}", k, mask))

    def add(self, reward: np.ndarray, info: dict) -> None:
        self.returns += reward
        self.terms += np.stack([info["terms"][t] for t in TERMS])
        self.counts += np.stack([info["T"], info["Ta"], info["Tr"]])
        self.contacts += info["contacts"]
        self.lured += info["lured"].mean(axis=1)
        if self.env.n_dec:
            self.dec_dist += info["deceiver_nearest_defender"].mean(axis=1)
        self.steps += 1

    def columns(self) -> dict[str, np.ndarray]:
        env, E = self.env, self.env.n_worlds
        cols: dict[str, np.ndarray] = {"episode": np.arange(self.first, self.first + E)}
        for i, name in enumerate(env.names):
            cols[f"return/{name}"] = self.returns[:, i]
        for col, k, mask in self.term_cols:
            cols[col] = self.terms[k][:, mask].sum(axis=1)
        cols["T"], cols["Ta"], cols["Tr"] = self.counts
        for i, name in enumerate(env.names):
            cols[f"contacts/{name}"] = self.contacts[:, i]
        cols["lured"] = self.lured / self.steps
        cols["deceiver_distance"] = self.dec_dist / self.steps if env.n_dec else np.full(E, np.nan)
        return cols

    def csv(self, header: bool) -> str:
        """The batch as CSV text (floats with 6 significant digits)."""
        cols = self.columns()
        lines = [",".join(cols)] if header else []
        fmt = [("{:d}" if np.issubdtype(v.dtype, np.integer) else "{:.6g}") for v in cols.values()]
        rows = zip(*cols.values())
        for row in rows:
            lines.append(",".join("" if (f != "{:d}" and np.isnan(x)) else f.format(x) for f, x in zip(fmt, row)))
        return "\n".join(lines) + "\n"


class Trainer:
    """One training run in ``run_dir``; see the module docstring."""

    def __init__(self, cfg: RunConfig, run_dir: Path):
        torch.set_num_threads(THREADS)
        retain_freed_memory()  # the update's temporaries stay mapped (faster; results unchanged)
        self.cfg, self.dir = cfg, Path(run_dir)
        streams = seed_streams(cfg.seed)
        self.env_rng = np.random.default_rng(streams["env"])
        self.replay_rng = np.random.default_rng(streams["replay"])
        self.noise_gen = torch.Generator().manual_seed(_int_seed(streams["noise"]))
        probe = BattlefieldEnv(cfg.scenario, n_worlds=1, seed=None)
        self.names, self.obs_dims, self.obs_pad = probe.names, probe.obs_dims, probe.obs_pad
        self.gaussian = cfg.maddpg.action_type == "gaussian"
        self.act_dim = 2 if self.gaussian else 5
        self.model = MADDPG(self.obs_dims, self.act_dim, cfg.maddpg, seed=_int_seed(streams["init"]))
        self.buffer = EpisodeReplayBuffer(cfg.maddpg.buffer_size, cfg.scenario.episode_len, probe.n_agents, self.obs_pad, self.act_dim)
        self.envs: dict[int, BattlefieldEnv] = {}
        self.episode = self.transitions = self.updates = 0
        self.log_bytes = 0
        self.latest_block: dict[str, int] | None = None
        self._block = np.zeros(3, dtype=np.int64)
        self.stop_requested = False
        self.git = git_state()  # of the checkout the run started from (kept across resumes)

    # ----------------------------------------------------------------- the loop
    def env(self, n_worlds: int) -> BattlefieldEnv:
        if n_worlds not in self.envs:
            self.envs[n_worlds] = BattlefieldEnv(self.cfg.scenario, n_worlds=n_worlds, seed=None)
        env = self.envs[n_worlds]
        env.rng = self.env_rng  # all batch sizes draw from the run's one start-state stream
        return env

    def to_u(self, act: np.ndarray) -> np.ndarray:
        return act.astype(np.float64) if self.gaussian else relaxed_to_u(act.astype(np.float64))

    def run_batch(self) -> EpisodeStats:
        """Play one batch of parallel episodes with exploration, storing and learning as it goes."""
        cfg = self.cfg
        E = min(cfg.run.n_worlds, cfg.episodes - self.episode)
        env = self.env(E)
        obs = env.reset().astype(np.float32)
        self.buffer.start_episodes(obs)
        stats = EpisodeStats(env, self.episode)
        done = np.zeros(E, dtype=np.float32)
        m = cfg.maddpg
        for t in range(cfg.scenario.episode_len):
            with torch.no_grad():
                a = self.model.act(torch.from_numpy(obs).transpose(0, 1), explore=True, noise_gen=self.noise_gen)
            act = a.transpose(0, 1).contiguous().numpy()  # (E, N, act_dim)
            next_obs, reward, info = env.step(self.to_u(act))
            obs = next_obs.astype(np.float32)
            self.buffer.add_step(t, act, reward.astype(np.float32), obs, done)
            stats.add(reward, info)
            before, self.transitions = self.transitions, self.transitions + E
            if len(self.buffer) >= m.learning_starts:
                for _ in range(self.transitions // m.update_every - before // m.update_every):
                    self.model.update(self.buffer.sample(self.replay_rng, m.batch_size, env.n_agents), self.noise_gen)
                    self.updates += 1
        self.episode += E
        return stats

    def train(self, progress: bool = True) -> None:
        """Train to ``cfg.episodes``, checkpointing every ``checkpoint_every`` episodes and on a
        stop signal; then write the log, the policies and the manifest."""
        cfg = self.cfg
        t0 = self._t_start = time.time()
        bar = _progress(cfg, self.episode) if progress else None
        handlers = _install_stop_handlers(self)
        try:
            with open(self.dir / PARTIAL_LOG, "ab") as log:
                last_ckpt = self.episode
                while self.episode < cfg.episodes:
                    stats = self.run_batch()
                    log.write(stats.csv(header=self.log_bytes == 0).encode())
                    log.flush()
                    self.log_bytes = log.tell()
                    self._track_blocks(stats)
                    (self.dir / PROGRESS).write_text(json.dumps({"episode": self.episode}))
                    if bar is not None:
                        bar.update(stats.env.n_worlds)
                        if self.latest_block:
                            bar.set_postfix(self.latest_block, refresh=False)
                    if self.episode < cfg.episodes and (
                        self.stop_requested or self.episode - last_ckpt >= cfg.run.checkpoint_every
                    ):
                        os.fsync(log.fileno())
                        self.save_checkpoint()
                        last_ckpt = self.episode
                        if self.stop_requested:
                            raise Interrupted(f"stopped at episode {self.episode:,} of {cfg.episodes:,}; checkpoint saved")
        finally:
            _restore_handlers(handlers)
            if bar is not None:
                bar.close()
        self.wall_seconds = self.prior_seconds + time.time() - t0
        self.finish()

    prior_seconds = 0.0

    def _track_blocks(self, stats: EpisodeStats) -> None:
        """Latest complete 1,000-episode sums of T, Ta, Tr, for the progress bar."""
        ep = stats.columns()["episode"]
        for k, e in enumerate(ep):
            self._block += stats.counts[:, k]
            if (e + 1) % 1000 == 0:
                self.latest_block = {"T": int(self._block[0]), "Ta": int(self._block[1]), "Tr": int(self._block[2])}
                self._block[:] = 0

    # ----------------------------------------------------------------- outputs
    def finish(self) -> None:
        d = self.dir
        (d / PROGRESS).unlink(missing_ok=True)
        raw = (d / PARTIAL_LOG).read_bytes()
        atomic_write_bytes(d / LOG, gzip_bytes(raw))
        save_policy(d / POLICY, self.model, self.names, self.obs_dims, self.cfg)
        write_manifest(d, self.cfg, {"train_wall_seconds": round(self.wall_seconds, 1), "updates": self.updates,
                                     "transitions": self.transitions, "git": self.git})
        (d / PARTIAL_LOG).unlink()
        for name in (CKPT, CKPT_OLD, CKPT_TMP):
            shutil.rmtree(d / name, ignore_errors=True)

    # ----------------------------------------------------------------- checkpoints
    def save_checkpoint(self) -> None:
        """Write checkpoint.tmp/ in full, then swap it in for checkpoint/ (never a half state)."""
        d = self.dir
        tmp = d / CKPT_TMP
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        tensors = {f"model.{k}": v.contiguous() for k, v in self.model.state_dict().items()}
        tensors["noise_gen_state"] = self.noise_gen.get_state()
        save_file(tensors, tmp / "model.safetensors")
        files = {"model.safetensors": sha256_file(tmp / "model.safetensors")}
        for key, arr in self.buffer.state_dict().items():
            name = f"buffer.{key}.npy"
            np.save(tmp / name, np.ascontiguousarray(arr), allow_pickle=False)
            files[name] = sha256_file(tmp / name)
        meta = {
            "format": CKPT_FORMAT,
            "code_version": code_version(),
            "config_digest": self.cfg.digest(),
            "experiment": self.cfg.experiment,
            "episode": self.episode,
            "transitions": self.transitions,
            "updates": self.updates,
            "log_bytes": self.log_bytes,
            "block": self._block.tolist(),
            "latest_block": self.latest_block,
            "wall_seconds": self.prior_seconds + (time.time() - getattr(self, "_t_start", time.time())),
            "env_rng": self.env_rng.bit_generator.state,
            "replay_rng": self.replay_rng.bit_generator.state,
            "git": self.git,
            "files": files,
        }
        for f in tmp.iterdir():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
        atomic_write_json(tmp / "meta.json", meta)
        if (d / CKPT).exists():
            shutil.rmtree(d / CKPT_OLD, ignore_errors=True)
            os.replace(d / CKPT, d / CKPT_OLD)
        os.replace(tmp, d / CKPT)
        shutil.rmtree(d / CKPT_OLD, ignore_errors=True)

    def load_checkpoint(self) -> None:
        d = self.dir
        src = d / CKPT if (d / CKPT / "meta.json").exists() else d / CKPT_OLD
        if not (src / "meta.json").exists():
            raise RunError(f"{d} has no checkpoint to resume from")
        try:
            meta = json.loads((src / "meta.json").read_text())
        except (OSError, ValueError) as err:
            raise RunError(f"checkpoint {src} is corrupt: meta.json unreadable ({err})") from None
        if meta.get("format") != CKPT_FORMAT:
            raise RunError(f"checkpoint {src} has format {meta.get('format')}, this code reads format {CKPT_FORMAT}")
        if meta.get("experiment") != self.cfg.experiment or meta.get("config_digest") != self.cfg.digest():
            raise RunError(
                f"checkpoint {src} belongs to another run (experiment {meta.get('experiment')!r}, other settings); "
                f"resume it with the command that started it (see {d / CONFIG})"
            )
        if meta.get("code_version") != code_version():
            raise RunError(
                f"checkpoint {src} was written by another code version ({str(meta.get('code_version'))[:12]}, "
                f"this is {code_version()[:12]}); it cannot resume to the same result"
            )
        for name, digest in meta["files"].items():
            path = src / name
            if not path.exists() or sha256_file(path) != digest:
                raise RunError(f"checkpoint {src} is corrupt or truncated: {name} does not match its sha256")
        try:
            tensors = load_file(src / "model.safetensors")
            self.noise_gen.set_state(tensors.pop("noise_gen_state"))
            self.model.load_state_dict({k[len("model."):]: v for k, v in tensors.items()})
            buf = {n[len("buffer."):-len(".npy")]: np.load(src / n, mmap_mode="r", allow_pickle=False)
                   for n in meta["files"] if n.startswith("buffer.")}
            self.buffer.load_state_dict(buf)
        except Exception as err:  # any decoding failure is a corrupt checkpoint
            raise RunError(f"checkpoint {src} could not be loaded: {err}") from None
        self.env_rng.bit_generator.state = meta["env_rng"]
        self.replay_rng.bit_generator.state = meta["replay_rng"]
        self.episode, self.transitions, self.updates = meta["episode"], meta["transitions"], meta["updates"]
        self.log_bytes = meta["log_bytes"]
        self._block = np.array(meta["block"], dtype=np.int64)
        self.latest_block = meta["latest_block"]
        self.prior_seconds = float(meta.get("wall_seconds", 0.0))
        self.git = meta.get("git", self.git)
        log = d / PARTIAL_LOG
        if not log.exists() or log.stat().st_size < self.log_bytes:
            raise RunError(f"{log} is shorter than the checkpoint records ({self.log_bytes} bytes); the run cannot resume")
        with open(log, "r+b") as f:
            f.truncate(self.log_bytes)


def gzip_bytes(raw: bytes) -> bytes:
    """Deterministic gzip (no timestamp or file name in the header)."""
    import io

    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0, compresslevel=9) as g:
        g.write(raw)
    return buf.getvalue()


def save_policy(path: Path, model: MADDPG, names, obs_dims, cfg: RunConfig) -> None:
    # one metadata key: safetensors does not keep the order of several
    info = {"agents": list(names), "obs_dims": list(obs_dims), "action_type": cfg.maddpg.action_type,
            "experiment": cfg.experiment, "seed": cfg.seed, "scenario": cfg.to_dict()["scenario"]}
    meta = {"policy": json.dumps(info, sort_keys=True)}
    tensors = {k: v.contiguous() for k, v in model.actor_state_dict().items()}
    tmp = path.with_name(path.name + ".tmp")
    save_file(tensors, tmp, metadata=meta)
    os.replace(tmp, path)


def write_manifest(run_dir: Path, cfg: RunConfig, extra: dict, command: list[str] | None = None) -> dict:
    """Manifest of a run folder: how to make it again and the sha256 of every output file."""
    import sys

    run_dir = Path(run_dir)
    old = json.loads((run_dir / MANIFEST).read_text()) if (run_dir / MANIFEST).exists() else {}
    outputs = {}
    for p in sorted(run_dir.iterdir()):
        if p.is_file() and p.name not in (MANIFEST, PARTIAL_LOG, PROGRESS) and not p.name.endswith(".tmp"):
            outputs[p.name] = {"sha256": sha256_file(p), "bytes": p.stat().st_size}
    manifest = {
        "experiment": cfg.experiment,
        "seed": cfg.seed,
        "config": cfg.to_dict(),
        "config_digest": cfg.digest(),
        "code_version": code_version(),
        "git": old.get("git", git_state()),
        "command": old.get("command", command or [os.path.basename(sys.executable), "-m", "replication", *sys.argv[1:]]),
        "reproduce": f"python -m replication train {cfg.experiment} --seed {cfg.seed} --episodes {cfg.episodes}"
        + "".join(f" --set {k}={v}" for k, v in overrides_of(cfg).items()),
        "threads": THREADS,
        "environment": environment(),
        **{k: v for k, v in old.items() if k in ("train_wall_seconds", "updates", "transitions", "test")},
        **extra,
        "outputs": outputs,
    }
    atomic_write_json(run_dir / MANIFEST, manifest)
    return manifest


def overrides_of(cfg: RunConfig) -> dict[str, object]:
    """The fields of cfg that differ from its experiment's registry defaults."""
    from replication.experiments import resolve

    base = resolve(cfg.experiment, cfg.seed, cfg.episodes).to_dict()
    now = cfg.to_dict()
    out = {}
    for group in ("scenario", "maddpg", "run"):
        for k, v in now[group].items():
            if base[group][k] != v:
                out[k] = v
    return out


def prepare_run_dir(cfg: RunConfig, run_dir: Path, resume: bool) -> Trainer:
    """Check the folder, then build a Trainer: fresh, or restored from its checkpoint."""
    d = Path(run_dir)
    if (d / MANIFEST).exists() and not (d / PARTIAL_LOG).exists():
        raise RunError(f"{d} holds a finished run ({MANIFEST} exists); choose another --out or delete it")
    has_ckpt = (d / CKPT / "meta.json").exists() or (d / CKPT_OLD / "meta.json").exists()
    if resume:
        if not (d / CONFIG).exists():
            raise RunError(f"--resume: {d} holds no run to resume")
        stored = json.loads((d / CONFIG).read_text())
        if stored != cfg.to_dict():
            raise RunError(f"--resume: {d} holds a run with another configuration (see {d / CONFIG}); give the same experiment, seed, --episodes and --set")
        trainer = Trainer(cfg, d)
        if has_ckpt:
            trainer.load_checkpoint()
        else:  # stopped before its first checkpoint: start over in place
            (d / PARTIAL_LOG).unlink(missing_ok=True)
        return trainer
    if d.exists() and any(d.iterdir()):
        if has_ckpt or (d / CONFIG).exists():
            raise RunError(f"{d} holds an unfinished run; add --resume to continue it, or choose another --out")
        raise RunError(f"{d} is not empty; choose an empty or new --out folder")
    d.mkdir(parents=True, exist_ok=True)
    atomic_write_json(d / CONFIG, cfg.to_dict())
    return Trainer(cfg, d)


def _progress(cfg: RunConfig, start: int):
    from tqdm import tqdm

    return tqdm(total=cfg.episodes, initial=start, unit="ep", desc=f"{cfg.experiment} seed {cfg.seed}",
                dynamic_ncols=True, mininterval=1.0, smoothing=0.05)


def _install_stop_handlers(trainer: Trainer):
    def handler(signum, frame):
        if trainer.stop_requested:  # a second signal stops at once
            raise KeyboardInterrupt
        trainer.stop_requested = True

    try:
        return {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread
        return {}


def _restore_handlers(handlers) -> None:
    for s, h in handlers.items():
        signal.signal(s, h)

