"""Behavioural fingerprints: short canonical trainings whose output digests stand for the code.

Each recipe trains one experiment family for 60 episodes (past warm-up: about 10 update rounds),
checkpoints once on the way, and plays 20 test episodes; its fingerprint is the sha256 over the
sha256 of each output file (config, log, policy, test log, test statistics; for "blocks", the
compact log too). The same recipes run through the command line give the same digests
(``recipe_command``), so they can be computed for any earlier commit.

Fingerprints hold on one numeric platform only (replication.numerics): another CPU, kernel
setting or BLAS rounds differently, and training amplifies it. data/certified.json therefore keys
them by platform ("platforms": platform id -> fingerprints, the platform, how they were made), and
names a reference commit. On a platform without a record, the reference is computed on the machine
at hand with the reference commit's own code (a git worktree) and cached outside the repository
(``reference``): the check then means "this checkout behaves like the code that made data/, here".

data/certified.json also lists every code version certified to give the fingerprints. A change of
code that keeps them is certified by ``python -m replication certify`` and leaves data/ current; a
change that alters one makes data/ stale. ``certify --baseline-commit C`` runs the recipes with
commit C's own code and, when they agree, certifies C's code version.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from datetime import date
from pathlib import Path

from replication import rundir, runfiles
from replication.evaluate import test_run
from replication.experiments import resolve
from replication.numerics import describe, platform_id
from replication.procs import die_with_parent
from replication.provenance import (
    CERTIFICATES,
    DIGEST_KEY,
    REFERENCE_COMMIT_KEY,
    REPO_DIR,
    atomic_write_json,
    certificate_problems,
    certificates,
    certificates_digest,
    code_version,
    git_state,
    sha256_file,
)
from replication.store import run_folders, update_index
from replication.train import Interrupted, prepare_run_dir

RECIPE_EPISODES = 60
RECIPE_TEST_EPISODES = 20
RECIPE_SET = {"n_worlds": 20, "learning_starts": 500, "batch_size": 64, "buffer_size": 5000, "checkpoint_every": 40}
RECIPES = {
    # family -> (experiment, extra --set)
    "main": ("main", {}),
    "control": ("control", {}),
    "sweep-nd0": ("sweep-nd0", {}),
    "deceivers-without-reward": ("main", {"deceiver_reward": "none"}),
    "target-contact-defender": ("main", {"target_contact": "defender", "c_prime": 2.0, "b": -0.3}),
    "defenders-near-targets": ("main", {"defender_spawn": "near_targets"}),
    # 60 episodes of 20 worlds in 40 rows: the buffer wraps twice, so eviction at capacity is exercised
    "buffer-at-capacity": ("main", {"buffer_size": 1000}),
    "deceivers-still": ("main", {"deceiver_motion": "still"}),
    "hidden-roles": ("main", {"defender_view": "nearest_first"}),
    "test-in-batches": ("main", {}),  # its test episodes: TEST_EPISODES_OF
}
TEST_EPISODES_OF = {"test-in-batches": 120}
"""Recipes that play other than RECIPE_TEST_EPISODES test episodes: 120 are played in two batches
(rollout.play's 100, then 20), as a published run's 1,000 are in ten."""
FILES = (runfiles.CONFIG, runfiles.LOG, runfiles.POLICY, runfiles.TEST_LOG, runfiles.TEST_STATS)
RESUMED_KEY = "main-resumed"
"""Fingerprint of the main recipe stopped at its checkpoint and resumed by a new trainer: it must
equal ``main`` (a resumed run equals an uninterrupted one), so it needs no reference of its own; and
its manifest's training counters (updates, transitions) must equal the uninterrupted run's."""
EXTRAS_KEY = "main-test-extras"
"""Fingerprint of the main recipe's test-phase extras (runfiles.TEST_EXTRAS), kept apart from ``main`` so
that code which adds them leaves the older fingerprints, and the runs they certify, as they were."""


def recipe_command(family: str, out: Path, python: str = sys.executable) -> list[str]:
    exp, extra = RECIPES[family]
    sets = {**RECIPE_SET, **extra}
    tests = TEST_EPISODES_OF.get(family, RECIPE_TEST_EPISODES)
    return [python, "-m", "replication", "train", exp, "--seed", "0", "--episodes", str(RECIPE_EPISODES), "--out", str(out),
            "--no-progress", "--test-episodes", str(tests), *[a for k, v in sets.items() for a in ("--set", f"{k}={v}")]]


def digest_of(run_dir: Path, files=FILES) -> str:
    lines = "".join(f"{name} {sha256_file(Path(run_dir) / name)}\n" for name in files)
    return hashlib.sha256(lines.encode()).hexdigest()


def extras_digest(run_dir: Path) -> str | None:
    """Digest of a recipe's test-phase extras, or None where the code that ran it wrote none."""
    if not all((Path(run_dir) / f).exists() for f in runfiles.TEST_EXTRAS):
        return None
    return digest_of(run_dir, runfiles.TEST_EXTRAS)


def run_recipe(family: str, out: Path, resumed: bool = False) -> str:
    """Train the family's recipe in-process into ``out``; its fingerprint. With ``resumed`` the
    training is stopped at its checkpoint (episode ``checkpoint_every``) and finished by a new
    trainer that resumes from it."""

    exp, extra = RECIPES[family]
    cfg = resolve(exp, 0, RECIPE_EPISODES, {**RECIPE_SET, **extra})
    trainer = prepare_run_dir(cfg, out, resume=False)
    if resumed:
        run_batch = trainer.learner.run_batch

        def stop_at_checkpoint():  # a stop request, as SIGTERM makes one, once the checkpoint is due
            stats = run_batch()
            if trainer.learner.episode >= RECIPE_SET["checkpoint_every"]:
                trainer.stop_requested = True
            return stats

        trainer.learner.run_batch = stop_at_checkpoint
        try:
            with contextlib.redirect_stderr(io.StringIO()):  # the stop's own note
                trainer.train(progress=False)
            raise RuntimeError("the resumed recipe did not stop at its checkpoint")
        except Interrupted:
            pass
        trainer = prepare_run_dir(cfg, out, resume=True)
    trainer.train(progress=False)
    test_run(out, TEST_EPISODES_OF.get(family, RECIPE_TEST_EPISODES))
    if family == "main":  # the compact log of published runs (replication.rundir.publish)
        rundir.publish(out, out.with_name(out.name + "-published"), "blocks")
    return digest_of(out)


def fingerprints(families=None) -> dict[str, str]:
    """Fingerprint of every recipe (or of ``families``), computed with this checkout's code."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for fam in families or RECIPES:
            out[fam] = run_recipe(fam, Path(tmp) / fam)
            if fam == "main":
                out["main-blocks"] = sha256_file(Path(tmp) / "main-published" / runfiles.BLOCKS)
                out[EXTRAS_KEY] = extras_digest(Path(tmp) / fam)
                out[RESUMED_KEY] = run_recipe(fam, Path(tmp) / RESUMED_KEY, resumed=True)
                counters = [{k: json.loads((Path(tmp) / d / runfiles.MANIFEST).read_text()).get(k) for k in ("updates", "transitions")}
                            for d in (fam, RESUMED_KEY)]
                if counters[0] != counters[1]:  # the manifest's training counters, which no file digest covers
                    out[RESUMED_KEY] = hashlib.sha256(f"counters differ: {counters}".encode()).hexdigest()
    return out


def recipe_set_id() -> str:
    """sha256 of the recipes' definitions (families, settings, lengths): a cached reference made
    from other recipes is not this one's."""
    spec = {"recipes": RECIPES, "set": RECIPE_SET, "episodes": RECIPE_EPISODES, "test_episodes": RECIPE_TEST_EPISODES,
            **({"test_episodes_of": TEST_EPISODES_OF} if TEST_EPISODES_OF else {})}
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def fingerprint_id(fps: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(fps, sort_keys=True).encode()).hexdigest()


@contextmanager
def worktree(commit: str):
    """A temporary git worktree of ``commit`` (its own code), removed on exit."""
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "tree"
        # FP16: a worktree whose folder a killed run left behind, or lost, is unregistered first
        subprocess.run(["git", "worktree", "prune"], cwd=REPO_DIR, capture_output=True)
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), commit], cwd=REPO_DIR, check=True, capture_output=True)
        try:
            yield tree
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=REPO_DIR, capture_output=True)


def _baseline(commit: str, families, skipped: list[str] | None = None) -> tuple[str, dict[str, str]]:
    """(code version, fingerprints) of commit ``commit``, computed with its own code (a git worktree).
    ``skipped`` gains the families whose settings did not exist at that commit."""
    with worktree(commit) as tree, tempfile.TemporaryDirectory() as tmp:
        cv = subprocess.run([sys.executable, "-c", "from replication.provenance import code_version; print(code_version())"],
                            cwd=tree, check=True, capture_output=True, text=True).stdout.strip()
        fps = {}
        for fam in families:
            out = Path(tmp) / fam
            res = subprocess.run(recipe_command(fam, out), cwd=tree, capture_output=True, text=True,
                                 preexec_fn=die_with_parent(os.getpid()))  # FP16: no orphan if this process is killed
            if res.returncode == 2 and ("unknown" in res.stderr or "must be one of" in res.stderr):
                if skipped is not None:
                    skipped.append(fam)
                continue  # the family's settings did not exist at that commit
            if res.returncode != 0:
                raise RuntimeError(f"recipe {fam} failed at commit {commit}: {res.stderr.strip()[-500:]}")
            fps[fam] = digest_of(out)
            if fam == "main" and extras_digest(out):
                fps[EXTRAS_KEY] = extras_digest(out)
            if fam == "main":  # the compact log, where that commit can make one
                pub = Path(tmp) / "main-published"
                res = subprocess.run([sys.executable, "-c", "import sys; from pathlib import Path; "
                                      "from replication.rundir import publish; "
                                      "publish(Path(sys.argv[1]), Path(sys.argv[2]), 'blocks')", str(out), str(pub)],
                                     cwd=tree, capture_output=True, text=True)
                if res.returncode == 0:
                    fps["main-blocks"] = sha256_file(pub / runfiles.BLOCKS)
    return cv, fps


def train_at_commit(commit: str, argv: list[str], out: Path) -> Path:
    """Run ``python -m replication train ARGV --out OUT`` with commit ``commit``'s own code; the
    run folder ``out`` (NoReference where the history lacks the commit)."""
    if not has_commit(commit):
        raise NoReference(f"commit {commit} is not in this checkout's git history (an exported tarball?); "
                          "the reference cannot be computed here. Use a git clone of the repository with its history.")
    with worktree(commit) as tree:
        res = subprocess.run([sys.executable, "-m", "replication", "train", *argv, "--out", str(out), "--no-progress"],
                             cwd=tree, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"training at commit {commit} failed: {res.stderr.strip()[-500:]}")
    return out


CACHE_ENV = "REPLICATION_CACHE"


def cache_dir() -> Path:
    """Where references computed on this machine are kept: $REPLICATION_CACHE, else
    $XDG_CACHE_HOME/replication, else ~/.cache/replication (outside the repository)."""
    import os

    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "replication"


def has_commit(commit: str, repo_dir: Path | None = None) -> bool:
    """Whether the repository's git history holds ``commit`` (False without git or history)."""
    try:
        res = subprocess.run(["git", "cat-file", "-e", f"{commit}^{{commit}}"], cwd=repo_dir or REPO_DIR, capture_output=True)
    except OSError:
        return False
    return res.returncode == 0


class NoReference(RuntimeError):
    """The reference for this platform is neither recorded nor computable here."""


def reference(pid: str | None = None, compute: bool = True, cert: dict | None = None) -> tuple[dict[str, str], str]:
    """The fingerprints that this checkout must give on numeric platform ``pid`` (default: this
    machine's), and where they come from: the platform's record in data/certified.json; else a
    reference computed earlier on this machine (cached under ``cache_dir()``, keyed by platform and
    commit); else, with ``compute``, the recipes run now with the reference commit's own code (a git
    worktree) and cached. NoReference where none of these is possible (no git history, as in an
    exported tarball)."""
    cert = certificates() if cert is None else cert
    pid = pid or platform_id()
    rec = cert.get("platforms", {}).get(pid)
    if rec and not (lacking := record_lacks(rec)):
        return dict(rec["fingerprints"]), f"data/certified.json, platform {pid}"
    commit = cert.get(REFERENCE_COMMIT_KEY)
    if not commit:
        raise NoReference("data/certified.json names no reference commit")
    if rec:  # a record made before some recipes existed: those are stale there, computed here
        return _completed(rec, lacking, pid, commit, compute)
    path = cache_dir() / "fingerprints" / pid / f"{commit}.json"
    if path.exists() or path.is_symlink():
        fps, why = read_cached(path, pid, commit)
        if fps is not None:
            return fps, f"computed on this machine with commit {commit[:10]} ({path})"
        if not compute:
            raise NoReference(f"the cached reference {path} is not used: {why}")
        print(f"reference: the cached reference {path} is not used ({why}); computing it again", file=sys.stderr)
    elif not compute:
        raise NoReference(f"no reference for platform {pid} recorded or cached")
    if not has_commit(commit):
        raise NoReference(f"platform {pid} has no record in data/certified.json, and its reference cannot be computed: "
                          f"that needs commit {commit} in the git history (this checkout has none). Use a git clone "
                          "of the repository with its history.")
    print(f"computing the reference fingerprints of platform {pid} with commit {commit[:10]}'s own code "
          "(a few minutes; cached)", file=sys.stderr)
    skipped: list[str] = []
    _, fps = _baseline(commit, list(RECIPES), skipped)
    path.unlink(missing_ok=True)  # a symbolic link or a refused file is replaced, not written through
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, cache_record(pid, commit, fps, skipped))
    return fps, f"computed on this machine with commit {commit[:10]} ({path})"


def record_lacks(rec: dict) -> list[str]:
    """Recipes a platform's record in data/certified.json has no fingerprint for (it was made before
    they existed) and does not list as skipped (settings newer than the reference commit)."""
    return [f for f in RECIPES if f not in rec.get("fingerprints", {}) and f not in rec.get("skipped", [])]


def _completed(rec: dict, lacking: list[str], pid: str, commit: str, compute: bool) -> tuple[dict[str, str], str]:
    """A platform's record completed with the recipes it lacks, run with the reference commit's own
    code on this machine (cached as a complete reference); never the record alone, as if current."""
    path = cache_dir() / "fingerprints" / pid / f"{commit}.json"
    source = (f"data/certified.json, platform {pid}, with {', '.join(lacking)} computed on this machine with "
              f"commit {commit[:10]} ({path})")
    if path.exists() or path.is_symlink():
        fps, why = read_cached(path, pid, commit)
        if fps is not None and all(fps.get(f) == v for f, v in rec["fingerprints"].items() if f in fps):
            return fps, source
        if not compute:
            raise NoReference(f"the cached reference {path} is not used: {why or 'it disagrees with the record'}")
    elif not compute:
        raise NoReference(f"the record of platform {pid} lacks {', '.join(lacking)}, and no reference for them is cached")
    if not has_commit(commit):
        raise NoReference(f"the record of platform {pid} lacks {', '.join(lacking)} (made before those recipes existed), "
                          f"and they cannot be computed here: that needs commit {commit} in the git history")
    print(f"reference: the record of platform {pid} lacks {', '.join(lacking)}; computing them with commit {commit[:10]}'s "
          "own code (a minute; cached)", file=sys.stderr)
    skipped: list[str] = list(rec.get("skipped", []))
    _, new = _baseline(commit, lacking, skipped)
    fps = {**rec["fingerprints"], **new}
    path.unlink(missing_ok=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, cache_record(pid, commit, fps, skipped))
    return fps, source


CACHE_KEYS = ("platform", "reference_commit", "recipes", "fingerprints", "skipped")
CACHE_DIGEST = "sha256"


def cache_record(pid: str, commit: str, fps: dict[str, str], skipped: list[str]) -> dict:
    """A cached reference: what it is of (platform, reference commit, recipe set), every recipe's
    fingerprint or its absence at that commit, and the sha256 of all of that."""
    rec = {"platform": pid, "reference_commit": commit, "recipes": recipe_set_id(), "fingerprints": dict(fps),
           "skipped": sorted(skipped)}
    rec[CACHE_DIGEST] = hashlib.sha256(json.dumps(rec, sort_keys=True).encode()).hexdigest()
    return rec


def read_cached(path: Path, pid: str, commit: str) -> tuple[dict[str, str] | None, str]:
    """(fingerprints, "") of a cached reference that is what it says it is, else (None, why not).

    It must be a file (not a link) of JSON with exactly ``CACHE_KEYS`` and its digest; name this
    platform, this reference commit and this recipe set; give each recipe a 64-hex fingerprint or
    list it as skipped (its settings did not exist at that commit), with ``main-blocks`` beside
    ``main``; and its digest must match. The digest catches damage and stale formats, not a
    deliberate forgery (it has no secret): the cache lies outside the repository, like a reader's
    own pip cache."""
    import re

    if path.is_symlink():
        return None, "a symbolic link"
    try:
        rec = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        return None, f"unreadable ({type(err).__name__})"
    if not isinstance(rec, dict):
        return None, f"not a cached reference (a JSON {type(rec).__name__})"
    if set(rec) != {*CACHE_KEYS, CACHE_DIGEST}:
        return None, "not a cached reference of this format (keys " + ", ".join(sorted(map(str, rec))[:6]) + ")"
    body = {k: rec[k] for k in CACHE_KEYS}
    if rec[CACHE_DIGEST] != hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest():
        return None, "its digest does not match its content (damaged or edited)"
    if rec["platform"] != pid:
        return None, f"made for platform {rec['platform']}, not {pid}"
    if rec["reference_commit"] != commit:
        return None, f"made with commit {str(rec['reference_commit'])[:10]}, not the reference commit {commit[:10]}"
    if rec["recipes"] != recipe_set_id():
        return None, "made with other recipes"
    fps, skipped = rec["fingerprints"], rec["skipped"]
    if not isinstance(fps, dict) or not isinstance(skipped, list) or not all(
            isinstance(v, str) and re.fullmatch(r"[0-9a-f]{64}", v) for v in fps.values()):
        return None, "malformed fingerprints"
    lacking = [f for f in RECIPES if f not in fps and f not in skipped]
    if "main" in fps and "main-blocks" not in fps:
        lacking.append("main-blocks")
    if lacking:
        return None, f"no fingerprint for {', '.join(lacking)}"
    return dict(fps), ""


def platform_record(fps: dict[str, str], how: str) -> dict:
    return {"platform": describe(), "fingerprints": fps, "date": date.today().isoformat(), "how": how}


def certify(reset: bool = False, baseline_commit: str | None = None, data_dir: Path = REPO_DIR / "data") -> int:
    """Compute the fingerprints on this numeric platform and certify this checkout's code version
    if they equal the platform's reference (see ``reference``; a platform without a record gains
    one, computed with the reference commit's code). ``reset`` starts a new certificate with this
    platform's fingerprints only (data/ then goes stale). A damaged or hand-edited certificates
    file is refused (restore it from git), never sealed with a new digest."""
    path = REPO_DIR / CERTIFICATES
    if baseline_commit and not has_commit(baseline_commit):
        print(f"certify: --baseline-commit {baseline_commit}: no such commit in this checkout's git history", file=sys.stderr)
        return 2
    if not reset and path.exists() and (bad := certificate_problems(path)):
        print(f"certify: {bad[0]}; restore it (e.g. `git checkout {CERTIFICATES}`) first", file=sys.stderr)
        return 1
    now = fingerprints()
    cert = certificates()
    pid = platform_id()
    git = git_state()
    if not reset:
        try:
            old, source = reference(pid, cert=cert)
        except NoReference as err:
            print(f"certify: {err}", file=sys.stderr)
            return 1
        changed = sorted(f for f in old if f in now and old[f] != now[f])
        missing = sorted(f for f in old if f not in now)
        if now.get(RESUMED_KEY) != now.get("main"):
            changed.append(f"{RESUMED_KEY} (a resumed run differs from the uninterrupted one)")
        if changed or missing:
            print(f"fingerprints changed on platform {pid}: {', '.join(changed + missing)} (reference: {source}). "
                  "This code does not reproduce the certified runs; data/ is stale. Use --reset to start a new certificate.",
                  file=sys.stderr)
            return 1
        platforms = cert.setdefault("platforms", {})
        if pid not in platforms or set(now) - set(platforms[pid]["fingerprints"]):
            how = platforms.get(pid, {}).get("how") or f"equal to the reference ({source})"
            if pid in platforms:
                added = sorted(set(now) - set(platforms[pid]["fingerprints"]))
                newer = [f for f in added if f not in old]
                how += (f"; {date.today().isoformat()}: {', '.join(sorted(set(added) - set(newer)))} added, equal to the "
                        f"reference ({source})" if set(added) - set(newer) else "")
                how += (f"; {date.today().isoformat()}: {', '.join(newer)} (settings newer than the reference commit, or "
                        "derived) added as computed with this code" if newer else "")
            platforms[pid] = platform_record(now, how)
    else:
        cert = {"platforms": {pid: platform_record(now, "computed with this code")}, REFERENCE_COMMIT_KEY: git["commit"]}
    versions = cert.setdefault("code_versions", {})
    entry = {"date": date.today().isoformat(), "on_commit": git["commit"], "dirty": git["dirty"],
             "fingerprint": fingerprint_id(now), "how": f"fingerprints computed with this code on platform {pid}"}
    versions.setdefault(code_version(), entry)
    if baseline_commit:
        cv, fps = _baseline(baseline_commit, list(RECIPES))
        differ = sorted(f for f in fps if fps[f] != now[f])
        if not fps or differ:
            print(f"commit {baseline_commit}: fingerprints {'missing' if not fps else 'differ: ' + ', '.join(differ)}; "
                  "its runs are not certified", file=sys.stderr)
            return 1
        versions[cv] = {"date": date.today().isoformat(), "on_commit": git["commit"], "dirty": git["dirty"],
                        "fingerprint": fingerprint_id({f: now[f] for f in fps}),
                        "how": f"fingerprints of {', '.join(sorted(fps))} computed with commit {baseline_commit}'s own "
                               f"code equal this code's on platform {pid}"}
        print(f"certified code version {cv[:12]} of commit {baseline_commit}")
        stamp_manifests(data_dir, cv, versions[cv])
    cert[DIGEST_KEY] = certificates_digest(cert)
    atomic_write_json(REPO_DIR / CERTIFICATES, cert)
    print(f"certified code version {code_version()[:12]} on platform {pid}; fingerprints: "
          + ", ".join(f"{k} {v[:12]}" for k, v in now.items()))
    return 0


def stamp_manifests(data_dir: Path, cv: str, entry: dict) -> None:
    """Record in each published manifest made by code version ``cv`` which fingerprint certified it
    and on which commit; then refresh data/index.json."""

    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        return
    for run in run_folders(data_dir)[0]:
        m = json.loads((run / runfiles.MANIFEST).read_text())
        if m.get("code_version") == cv and "certified" not in m:
            m["certified"] = {k: entry[k] for k in ("fingerprint", "on_commit", "date", "how")}
            atomic_write_json(run / runfiles.MANIFEST, m)
        update_index(data_dir, str(run.relative_to(data_dir)))
