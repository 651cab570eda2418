"""The run folder: its lock, the manifest, the policy file, checkpoints, and the loading of a
finished run. The files' names, and the folder's layout, are those of ``replication.runfiles``
(every name re-exported here).
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import shutil
import stat
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from replication.env.config import ConfigError
from replication.env.world import BattlefieldEnv
from replication.learner import THREADS, Learner
from replication.metrics import blocks, frame_csv_bytes, gzip_bytes
from replication.numerics import describe, platform_id
from replication.policy import Policy
from replication.provenance import (
    atomic_write_bytes,
    atomic_write_json,
    certificates,
    code_version,
    environment,
    equivalent_versions,
    git_state,
    naming,
    sha256_file,
)
from replication.runconfig import RunConfig
from replication.runfiles import (
    BLOCKS,
    CKPT,
    CKPT_OLD,
    CKPT_TMP,
    CONFIG,
    INDEX,
    LOCK,
    LOG,
    MANIFEST,
    PARTIAL_LOG,
    POLICY,
    PUBLISHED,
    REPLAY,
    WORK_FILES,
)

BUFFER_ARRAYS = ("obs", "act", "rew", "done")
CKPT_FORMAT = 2
META_DIGEST = "meta_sha256"
"""Key of a checkpoint's meta.json holding the sha256 of the rest of its content (canonical JSON);
the content lists the sha256 of every file the checkpoint names, so the digest covers them too.
Checked on resume; a checkpoint written before this key existed (format 1, or 2 without it) is
read without it."""


class RunError(Exception):
    """A run cannot start or continue (bad folder, busy folder, incompatible checkpoint)."""


class RunFileError(RunError):
    """A run's file is missing, corrupt, or disagrees with its manifest or configuration. The
    message names the file and what is wrong."""


# ----------------------------------------------------------------- lock
class RunLock:
    """An exclusive lock on a folder (flock on its .lock file, which holds the holder's pid).

    Released when the holder closes it or exits, however it exits (the kernel drops the flock).
    ``release`` removes the .lock file if this lock created it, or with ``done`` (the holder
    completed its work: a .lock file it found, which only a killed process leaves, is a work file
    of that work). Otherwise (a refused or failed command) a .lock file that was there before gets
    its old content back and stays: the folder is left as it was found."""

    def __init__(self, folder: Path, what: str = "run folder"):
        self.path = Path(folder) / LOCK
        while True:
            try:
                self.fd, self.created = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644), True
            except FileExistsError:
                try:
                    self.fd, self.created = os.open(self.path, os.O_RDWR), False
                except FileNotFoundError:  # removed by its holder in between
                    continue
            try:
                fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as err:
                if err.errno not in (errno.EAGAIN, errno.EACCES):
                    os.close(self.fd)
                    raise
                holder = os.pread(self.fd, 32, 0).decode(errors="replace").strip() or "unknown"
                os.close(self.fd)
                raise RunError(f"{folder}: another process (pid {holder}) is writing this {what}; wait for it or stop it") from None
            try:  # the holder may have released and removed the file between our open and flock
                if os.fstat(self.fd).st_ino == os.stat(self.path).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(self.fd)
        self.previous = None if self.created else os.pread(self.fd, os.fstat(self.fd).st_size, 0)
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"{os.getpid()}\n".encode(), 0)

    def release(self, done: bool = False) -> None:
        if self.fd is not None:
            try:
                if self.created or done:
                    self.path.unlink(missing_ok=True)
                else:
                    os.ftruncate(self.fd, 0)
                    os.pwrite(self.fd, self.previous, 0)
            finally:
                os.close(self.fd)
                self.fd = None

    def __enter__(self) -> "RunLock":
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.release(done=exc_type is None)


def lock(folder: Path, what: str = "run folder") -> RunLock:
    Path(folder).mkdir(parents=True, exist_ok=True)
    return RunLock(folder, what)


def lock_holder(folder: Path) -> str | None:
    """Who holds the folder's .lock: None if there is no .lock file (an entry of that name that is
    not a plain file is no lock), "" if there is one that no process holds (a command that was
    killed left it; the folder's other files are as that command left them), else the holder's
    pid as it wrote it."""
    path = Path(folder) / LOCK
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except FileNotFoundError:
        return None
    except OSError as err:
        return None if err.errno == errno.ELOOP else "unknown"  # ELOOP: a symbolic link
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return ""
    finally:
        os.close(fd)


# ----------------------------------------------------------------- config and manifest
def read_json(path: Path, what: str, read: Callable[[Path], bytes] | None = None) -> Any:
    """The JSON file at ``path`` (``read``: how to get its bytes; default: from disk); RunFileError
    naming ``what`` if it is missing or not JSON."""
    try:
        return json.loads(read(Path(path)) if read else Path(path).read_text())
    except FileNotFoundError:
        raise RunFileError(f"{path}: missing ({what})") from None
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise RunFileError(f"{path}: corrupt {what} ({type(err).__name__}: {err})") from None


def read_config(run_dir: Path, read: Callable[[Path], bytes] | None = None) -> RunConfig:
    path = Path(run_dir) / CONFIG
    try:
        return RunConfig.from_dict(read_json(path, "run configuration", read))
    except ConfigError as err:
        raise RunFileError(f"{path}: not a valid run configuration ({err})") from None


def write_config(run_dir: Path, cfg: RunConfig) -> None:
    atomic_write_bytes(Path(run_dir) / CONFIG, cfg.config_bytes())


def is_finished(run_dir: Path) -> bool:
    """Training finished: the manifest exists and no partial log is left."""
    d = Path(run_dir)
    return (d / MANIFEST).exists() and not (d / PARTIAL_LOG).exists()


def is_tested(run_dir: Path) -> bool:
    """Finished with its test episodes played (the manifest records them): such a folder is sealed,
    and test and render write elsewhere."""
    d = Path(run_dir)
    if not is_finished(d):
        return False
    try:
        manifest = json.loads((d / MANIFEST).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(manifest, dict) and "test" in manifest


DATA_INDEX = INDEX
"""The file that marks a data folder (replication.runfiles.INDEX): everything under it is read-only."""


def _holds_json(path: Path, keys: tuple[str, ...] = ()) -> bool:
    """``path`` holds a JSON object with these keys (which tells this package's files from others of
    the same name)."""
    try:
        obj = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(obj, dict) and all(k in obj for k in keys)


def data_folder_of(path: Path) -> Path | None:
    """The data folder (one holding index.json) that ``path`` is or lies in, once ``..`` and
    symbolic links are resolved; None if none."""
    real = Path(path).resolve()
    for d in (real, *real.parents):
        try:
            index = json.loads((d / DATA_INDEX).read_text())
        except (OSError, UnicodeDecodeError, ValueError):
            continue
        if isinstance(index, dict) and all(isinstance(v, str) and len(v) == 64 for v in index.values()):
            return d
    return None


def foreign_folder(dest: Path) -> str | None:
    """Why ``dest`` may not receive another run's outputs (test episodes, animations), or None:
    once ``..`` and symbolic links are resolved, it is a run folder (one holding a manifest, a run
    configuration, a checkpoint or a partial log), lies inside one, or lies in a data folder."""
    if (data := data_folder_of(dest)) is not None:
        return f"{dest} is in the data folder {data} (published runs are read-only)"
    real = Path(dest).resolve()
    for d in (real, *real.parents):
        where = "is" if d == real else "lies inside"
        run_config = _holds_json(d / CONFIG, ("experiment", "scenario", "maddpg", "run"))
        if d == real:
            is_run = (d / MANIFEST).is_file() or run_config
        else:  # a folder above dest: only a run's manifest and configuration together mark it
            is_run = run_config and _holds_json(d / MANIFEST, ("outputs",))
        if is_run:
            return f"{dest} {where} the run folder {d}"
        if (d / PARTIAL_LOG).is_file() or has_checkpoint(d):
            return f"{dest} {where} the folder of an unfinished run, {d}"
    return None


def refuse_stray_files(run_dir: Path) -> None:
    """RunError naming the files of ``run_dir`` that no run writes (K19: a file put into a run
    folder from outside is never sealed into its manifest as an output)."""
    known = {*PUBLISHED["full"], *PUBLISHED["blocks"], *WORK_FILES}
    stray = [p.name for p in sorted(Path(run_dir).iterdir()) if (p.is_file() or p.is_symlink()) and p.name not in known
             and not p.name.endswith(".tmp")]
    if stray:
        raise RunError(f"{run_dir} holds {', '.join(stray[:3])}, which no run writes; remove it, then run the same "
                       "command again (with --resume where training stopped)")


def write_manifest(run_dir: Path, cfg: RunConfig, extra: dict, command: list[str] | None = None, *,
                   reproduce: str) -> dict:
    """Manifest of a run folder: how to make it again and the sha256 of every output file.
    ``reproduce``: the command line that trains the run again (``replication.experiments.reproduce_line``)."""
    run_dir = Path(run_dir)
    old = read_json(run_dir / MANIFEST, "manifest") if (run_dir / MANIFEST).exists() else {}
    refuse_stray_files(run_dir)
    outputs = {}
    for p in sorted(run_dir.iterdir()):
        if p.is_file() and p.name not in (MANIFEST, *WORK_FILES) and not p.name.endswith(".tmp"):
            outputs[p.name] = {"sha256": sha256_file(p), "bytes": p.stat().st_size}
    manifest = {
        "experiment": cfg.experiment,
        "seed": cfg.seed,
        "config": cfg.to_dict(),
        "config_digest": cfg.digest(),
        "code_version": old.get("code_version", code_version()),
        "git": old.get("git", git_state()),
        "command": old.get("command", command or [os.path.basename(sys.executable), "-m", "replication", *sys.argv[1:]]),
        "reproduce": reproduce,
        "threads": THREADS,
        "environment": environment(),
        "numeric_platform": old.get("numeric_platform") or {**describe(THREADS), "id": platform_id(describe(THREADS))},
        **_certification(old.get("code_version", code_version())),
        **{k: v for k, v in old.items() if k in ("train_wall_seconds", "updates", "transitions", "test")},
        **extra,
        "outputs": outputs,
    }
    atomic_write_json(run_dir / MANIFEST, manifest)
    return manifest


def _certification(cv: str) -> dict:
    """The fingerprint that certifies code version ``cv`` (data/certified.json), if it is certified."""
    entry = certificates().get("code_versions", {}).get(cv)
    return {"fingerprint": entry["fingerprint"]} if entry else {}


# ----------------------------------------------------------------- policy
def _as_os_error(err: SafetensorError, path: Path) -> OSError:
    """An OSError naming ``path`` for a safetensors write that failed (it reports a full disk or a
    refused write as a SafetensorError)."""
    import re

    code = re.search(r"os error (\d+)", str(err))
    number = int(code.group(1)) if code else errno.EIO
    return OSError(number, os.strerror(number) if code else str(err), str(path))


def _usual_mode(path: Path) -> None:
    """Give a file safetensors wrote (mode 0600) the mode of the run's other files (0666 less the umask)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def write_policy(run_dir: Path, learner: Learner) -> None:
    atomic_write_bytes(Path(run_dir) / POLICY, learner.policy_bytes())


def published_bytes(run_dir: Path, name: str, manifest: dict) -> bytes:
    """The bytes of the run's published file ``name``, checked against the sha256 that ``manifest``
    (the run's, already read) lists for it (RunFileError if missing or different)."""
    path = Path(run_dir) / name
    if not path.exists():
        raise RunFileError(f"{path}: missing (listed in the manifest)")
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != ((manifest.get("outputs") or {}).get(name) or {}).get("sha256"):
        raise RunFileError(f"{path}: sha256 does not match the manifest (file changed or corrupt)")
    return data


def open_run(run_dir: Path) -> tuple[RunConfig, Policy]:
    """A finished run's configuration and policies, after checking every file the manifest lists
    against its sha256 and the configuration against the policy's shapes (RunFileError otherwise)."""
    d = Path(run_dir)
    if not d.is_dir():
        raise RunFileError(f"{d}: no such run folder")
    if not is_finished(d):
        raise RunFileError(f"{d}: holds no finished run (no {MANIFEST}, or training unfinished)")
    manifest = read_json(d / MANIFEST, "manifest")
    outputs = manifest.get("outputs") if isinstance(manifest, dict) else None
    if not isinstance(outputs, dict) or not all(isinstance(outputs.get(n), dict) for n in (POLICY, CONFIG)):
        raise RunFileError(f"{d / MANIFEST}: corrupt manifest (no outputs listing {POLICY} and {CONFIG} with their sha256)")
    for name in (CONFIG, POLICY):
        published_bytes(d, name, manifest)
    cfg = read_config(d)
    try:
        policy = Policy(d / POLICY)
    except (SafetensorError, ValueError, KeyError, OSError) as err:
        raise RunFileError(f"{d / POLICY}: not a readable policy file ({type(err).__name__}: {err})") from None
    probe = BattlefieldEnv(cfg.scenario, n_worlds=1, seed=None)  # the scene's agents and observation widths
    if policy.agents != list(probe.names) or policy.obs_dims != list(probe.obs_dims) \
            or policy.action_type != cfg.maddpg.action_type or policy.obs_pad != probe.obs_pad:
        raise RunFileError(f"{d / POLICY}: its agents or shapes disagree with {d / CONFIG}")
    return cfg, policy


def load_policy(run_dir: str | Path) -> Policy:
    """The final (noise-free) policies of the finished run in ``run_dir`` (checked, see open_run)."""
    return open_run(Path(run_dir))[1]


# ----------------------------------------------------------------- checkpoints
def has_checkpoint(run_dir: Path) -> bool:
    d = Path(run_dir)
    return (d / CKPT / "meta.json").exists() or (d / CKPT_OLD / "meta.json").exists()


def checkpoint_code_version(run_dir: Path) -> str | None:
    return (_checkpoint_meta(run_dir) or {}).get("code_version")


def _rows_digest(arr: np.ndarray) -> str:
    """sha256 of an array's data (C order), the digest a checkpoint records for its row files."""
    return hashlib.sha256(memoryview(np.ascontiguousarray(arr)).cast("B")).hexdigest()


def _write_rows(folder: Path, name: str, arr: np.ndarray) -> str:
    """np.save ``arr`` to folder/name, fsynced; returns the digest of its data, computed from
    memory (nothing is read back)."""
    arr = np.ascontiguousarray(arr)
    with naming(folder / name), open(folder / name, "wb") as f:
        np.save(f, arr, allow_pickle=False)
        f.flush()
        os.fsync(f.fileno())
    return _rows_digest(arr)


def _ring_ranges(first: int, last: int, n_rows: int) -> list[tuple[int, int, int]]:
    """The buffer rows written by episodes [first, last) (episode e fills row e % n_rows), as
    (episode of the range's first row, row from, row to) contiguous ranges, oldest first."""
    first = max(first, last - n_rows)
    out = []
    e = first
    while e < last:
        r = e % n_rows
        n = min(last - e, n_rows - r)
        out.append((e, r, r + n))
        e += n
    return out


def _checkpoint_meta(run_dir: Path) -> dict | None:
    d = Path(run_dir)
    for name in (CKPT, CKPT_OLD):
        try:
            meta = json.loads((d / name / "meta.json").read_text())
        except (OSError, ValueError):
            continue
        return meta if isinstance(meta, dict) else None
    return None


def _meta_digest(meta: dict) -> str:
    """sha256 of a checkpoint meta's canonical JSON, without its META_DIGEST key."""
    rest = {k: v for k, v in meta.items() if k != META_DIGEST}
    return hashlib.sha256(json.dumps(rest, sort_keys=True).encode()).hexdigest()


def save_checkpoint(run_dir: Path, learner: Learner, extra: dict) -> None:
    """Write checkpoint.tmp/ in full, then swap it in for checkpoint/ (never a half state).

    The replay buffer is kept as immutable row files in replay/: each checkpoint writes only the
    rows filled since the previous one (episode e fills row e mod n_rows) and lists, oldest first,
    the row files still live with the sha256 of their data (computed from memory); files no
    checkpoint lists are removed after the swap. ``extra``: JSON-able state of the caller (log length, wall time, ...),
    returned by load. If writing fails (a full disk, say; an OSError naming the file), checkpoint.tmp/
    is removed and the previous checkpoint stays the one a resume reads."""
    d = Path(run_dir)
    tmp = d / CKPT_TMP
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        _write_checkpoint(d, tmp, learner, extra)
    except SafetensorError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise _as_os_error(err, tmp / "model.safetensors") from None
    except Exception:  # a full disk, say: the previous checkpoint stays the one to resume from
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _write_checkpoint(d: Path, tmp: Path, learner: Learner, extra: dict) -> None:
    tmp.mkdir()
    tensors, arrays, scalars = learner.state()
    save_file(tensors, tmp / "model.safetensors")
    _usual_mode(tmp / "model.safetensors")
    files = {"model.safetensors": sha256_file(tmp / "model.safetensors")}
    buf, now = learner.buffer, learner.episode
    prev = _checkpoint_meta(d)
    if prev is not None and prev.get("format") == CKPT_FORMAT and prev.get("config_digest") == learner.cfg.digest() \
            and prev.get("episode", now + 1) <= now:
        since, chunks = prev["episode"], [c for c in prev["replay"] if c["last"] > now - buf.n_rows]
    else:
        since, chunks = 0, []
    rows = d / REPLAY
    rows.mkdir(exist_ok=True)
    for first, r0, r1 in _ring_ranges(since, now, buf.n_rows):
        name = f"rows-{first}-{first + r1 - r0}"
        digests = {a: _write_rows(rows, f"{name}.{a}.npy", getattr(buf, a)[r0:r1]) for a in BUFFER_ARRAYS}
        chunks.append({"name": name, "first": first, "last": first + r1 - r0, "row": r0, "sha256": digests})
    meta = {"format": CKPT_FORMAT, "code_version": code_version(), "config_digest": learner.cfg.digest(),
            "experiment": learner.cfg.experiment, "numeric_platform": platform_id(describe(THREADS)), **scalars, **extra,
            "buffer_counters": arrays["counters"].tolist(), "replay": chunks, "files": files}
    meta[META_DIGEST] = _meta_digest(json.loads(json.dumps(meta)))
    with open(tmp / "model.safetensors", "rb") as fh:
        os.fsync(fh.fileno())
    atomic_write_json(tmp / "meta.json", meta)
    if (d / CKPT).exists():
        shutil.rmtree(d / CKPT_OLD, ignore_errors=True)
        os.replace(d / CKPT, d / CKPT_OLD)
    os.replace(tmp, d / CKPT)
    shutil.rmtree(d / CKPT_OLD, ignore_errors=True)
    live = {f"{c['name']}.{a}.npy" for c in chunks for a in BUFFER_ARRAYS}
    for f in rows.iterdir():  # row files of earlier checkpoints; nothing else is touched
        if f.name not in live and f.name.startswith("rows-") and f.name.endswith(".npy") and f.is_file():
            f.unlink()


def checkpoint_meta_path(run_dir: Path) -> Path:
    """The meta.json of the checkpoint a resume reads (checkpoint/, else checkpoint.old/)."""
    d = Path(run_dir)
    return (d / CKPT if (d / CKPT / "meta.json").exists() else d / CKPT_OLD) / "meta.json"


def load_checkpoint(run_dir: Path, learner: Learner) -> dict:
    """Restore ``learner`` from the folder's checkpoint; returns the meta (with the caller's extra)."""
    d = Path(run_dir)
    src = checkpoint_meta_path(d).parent
    if not (src / "meta.json").exists():
        raise RunError(f"{d} has no checkpoint to resume from")
    try:
        meta = json.loads((src / "meta.json").read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise RunFileError(f"{src / 'meta.json'}: unreadable, the checkpoint is corrupt ({type(err).__name__}: {err})") from None
    if not isinstance(meta, dict):
        raise RunFileError(f"{src / 'meta.json'}: corrupt checkpoint (not a JSON object)")
    if meta.get("format") not in (1, CKPT_FORMAT):
        raise RunFileError(f"checkpoint {src} has format {meta.get('format')}, this code reads formats 1 and {CKPT_FORMAT}")
    need = {"files": dict, "episode": int, "transitions": int, "updates": int, "env_rng": dict, "replay_rng": dict,
            **({"replay": list, "buffer_counters": list} if meta["format"] == CKPT_FORMAT else {})}
    wrong = [k for k, t in need.items() if isinstance(meta.get(k), bool) or not isinstance(meta.get(k), t)]
    if wrong:
        raise RunFileError(f"{src / 'meta.json'}: corrupt checkpoint ({', '.join(wrong)} missing or malformed)")
    cfg = learner.cfg
    if meta.get("experiment") != cfg.experiment or meta.get("config_digest") != cfg.digest():
        raise RunError(
            f"checkpoint {src} belongs to another run (experiment {meta.get('experiment')!r}, other settings); "
            f"resume it with the command that started it (see {d / CONFIG})"
        )
    if meta.get("code_version") not in equivalent_versions():
        raise RunError(
            f"checkpoint {src} was written by another code version ({str(meta.get('code_version'))[:12]}, "
            f"this is {code_version()[:12]}); it cannot resume to the same result"
        )
    if meta["format"] == CKPT_FORMAT and META_DIGEST in meta and meta[META_DIGEST] != _meta_digest(meta):
        raise RunFileError(f"{src / 'meta.json'}: edited or corrupt (its content does not match the sha256 it records); "
                           "the run cannot resume from this checkpoint")
    here = platform_id(describe(THREADS))
    if meta.get("numeric_platform", here) != here:  # checkpoints written before the key existed: not known
        raise RunError(
            f"checkpoint {src} was written on numeric platform {meta['numeric_platform']}, and this machine is {here}; "
            "training amplifies their rounding differences, so the resumed run would match no run trained on either: "
            "resume it where it started (the same CPU kind and ATEN_CPU_CAPABILITY/MKL_CBWR settings), or train it "
            "again here in a new folder"
        )
    for name, digest in meta["files"].items():
        path = src / name
        if not path.is_file() or sha256_file(path) != digest:
            raise RunFileError(f"checkpoint {src} is corrupt or truncated: {path.name} does not match its sha256")
    if meta["format"] == CKPT_FORMAT:
        for c in meta["replay"]:
            if not (isinstance(c, dict) and isinstance(c.get("name"), str) and isinstance(c.get("sha256"), dict)):
                raise RunFileError(f"{src / 'meta.json'}: corrupt checkpoint (malformed replay entry {c!r:.80})")
            for a in BUFFER_ARRAYS:
                path = d / REPLAY / f"{c['name']}.{a}.npy"
                try:
                    ok = _rows_digest(np.load(path, mmap_mode="r", allow_pickle=False)) == c["sha256"].get(a)
                except (OSError, ValueError):
                    ok = False
                if not ok:
                    raise RunFileError(f"checkpoint {src} is corrupt or truncated: {path.name} does not match its sha256")
    try:
        tensors = load_file(src / "model.safetensors")
        if meta["format"] == 1:  # the whole buffer inside the checkpoint
            arrays = {n[len("buffer."):-len(".npy")]: np.load(src / n, mmap_mode="r", allow_pickle=False)
                      for n in meta["files"] if n.startswith("buffer.")}
        else:
            buf = learner.buffer
            for c in meta["replay"]:
                for a in BUFFER_ARRAYS:
                    rows = np.load(d / REPLAY / f"{c['name']}.{a}.npy", mmap_mode="r", allow_pickle=False)
                    getattr(buf, a)[c["row"]:c["row"] + len(rows)] = rows
            h = int(meta["buffer_counters"][6])
            arrays = {a: getattr(buf, a)[:h] for a in BUFFER_ARRAYS}
            arrays["counters"] = np.asarray(meta["buffer_counters"], dtype=np.int64)
        learner.load_state(tensors, arrays, meta)
    except Exception as err:  # any decoding failure is a corrupt checkpoint
        raise RunFileError(f"checkpoint {src} could not be loaded: {err}") from None
    return meta


def remove_checkpoints(run_dir: Path) -> None:
    for name in (CKPT, CKPT_OLD, CKPT_TMP, REPLAY):
        shutil.rmtree(Path(run_dir) / name, ignore_errors=True)


# ----------------------------------------------------------------- publishing
def published_files(run_dir: Path) -> tuple[str, ...]:
    """The files a published run holds (by the training log it keeps)."""
    return PUBLISHED["blocks" if (Path(run_dir) / BLOCKS).exists() else "full"]


def publish(work: Path, dest: Path, log: str = "full") -> dict:
    """Copy a finished, tested run from its work folder into ``dest`` (replacing an older copy at
    once: the new copy is built beside it and renamed). With ``log="blocks"`` the training log is
    kept as 100-episode blocks and the manifest records the full log's sha256. Returns the manifest."""
    import pandas as pd


    work, dest = Path(work), Path(dest)
    problems = [p for p in manifest_problems(work) if not any(p.startswith(f"{work / w}:") for w in WORK_FILES)]
    if problems:
        raise RunFileError(f"{work} cannot be published: " + "; ".join(problems))
    manifest = read_json(work / MANIFEST, "manifest")
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    names = PUBLISHED[log]
    for name in names:
        if name == BLOCKS:
            full = pd.read_csv(work / LOG)
            (tmp / BLOCKS).write_bytes(gzip_bytes(frame_csv_bytes(blocks(full))))
        elif name != MANIFEST:
            shutil.copy2(work / name, tmp / name)
    if log == "blocks":
        manifest["log"] = {"kept": BLOCKS, "block_episodes": 100, "full": {LOG: manifest["outputs"][LOG]}}
    manifest["outputs"] = {n: {"sha256": sha256_file(tmp / n), "bytes": (tmp / n).stat().st_size}
                           for n in sorted(names) if n != MANIFEST}
    atomic_write_json(tmp / MANIFEST, manifest)
    replace_folder(tmp, dest)
    return manifest


def replace_folder(new: Path, dest: Path) -> None:
    """Put the complete folder ``new`` in place of ``dest`` (an older copy, if any, is moved aside
    first and removed after): ``dest`` is never a half-written folder."""
    old = dest.with_name(dest.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if dest.exists():
        os.replace(dest, old)
    os.replace(new, dest)
    shutil.rmtree(old, ignore_errors=True)


def manifest_problems(run: Path, read: Callable[[Path], bytes] | None = None) -> list[str]:
    """What in one run folder disagrees with its manifest: missing, changed or unlisted files, and
    a manifest that does not describe its own configuration. ``read``: how to get a file's bytes
    (default: from disk, hashed in chunks; replication.dataview passes its cached reader, so a file
    checked here is not read again when it is used)."""
    run = Path(run)
    mpath = run / MANIFEST
    if not mpath.exists():
        return [f"{run}: no {MANIFEST}"]
    try:
        manifest = read_json(mpath, "manifest", read)
        outputs = manifest["outputs"]
        assert isinstance(outputs, dict)
    except (RunFileError, KeyError, TypeError, AssertionError) as err:
        return [f"{mpath}: unreadable or corrupt manifest ({err})"]
    problems = []
    if mpath.is_symlink():
        problems.append(f"{mpath}: a symbolic link, not a file (a run's files are its own)")
    for name, rec in outputs.items():
        p = run / name
        if not isinstance(rec, dict) or not isinstance(rec.get("sha256"), str) or Path(name).name != name:
            problems.append(f"{mpath}: corrupt manifest (outputs entry {name!r:.80} is {rec!r:.80})")
        elif p.is_symlink():
            problems.append(f"{p}: a symbolic link, not a file (a run's files are its own)")
        elif not p.is_file():
            problems.append(f"{p}: listed in the manifest but missing")
        elif (hashlib.sha256(read(p)).hexdigest() if read else sha256_file(p)) != rec.get("sha256"):
            problems.append(f"{p}: sha256 does not match the manifest")
    holder = lock_holder(run)
    if holder:
        problems.append(f"{run / LOCK}: process {holder} is writing this run; verify it when that is done")
    for p in run.iterdir():
        if p.name != MANIFEST and p.name not in outputs and not (p.name == LOCK and holder == ""):
            problems.append(f"{p}: not listed in the manifest")
    if CONFIG in outputs and (run / CONFIG).exists() and not problems:
        try:
            cfg = read_config(run, read)
        except RunFileError as err:
            problems.append(str(err))
        else:
            for key, want in (("config_digest", cfg.digest()), ("experiment", cfg.experiment), ("seed", cfg.seed)):
                if manifest.get(key) != want:
                    problems.append(f"{mpath}: {key} {manifest.get(key)!r} disagrees with {CONFIG} ({want!r})")
            if manifest.get("config") != cfg.to_dict():
                problems.append(f"{mpath}: its config disagrees with {CONFIG}")
    return problems
