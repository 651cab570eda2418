"""Where a result came from: code version, git state, packages, machine; sha256 and atomic writes."""

from __future__ import annotations

import ast
import contextlib
import errno
import hashlib
import json
import os
import platform
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent
# The modules from which the code that decides a run's bytes is found: the training step and the
# test episodes. The code version covers these and every module of the package they import, at any
# depth (``result_modules``); I/O, messages, the CLI and progress bars live outside that set.
RESULT_ROOTS = ("replication.learner", "replication.rollout")
CERTIFICATES = "data/certified.json"
REFERENCE_COMMIT_KEY = "reference_commit"
"""The key of data/certified.json naming the commit whose code computes a new platform's reference."""
DIGEST_KEY = "digest"
"""The key of data/certified.json holding the sha256 of the rest of the file (certificates_digest)."""
PACKAGES = ("numpy", "torch", "pandas", "safetensors", "pettingzoo", "gymnasium", "matplotlib")


def _code_of(source: str) -> str:
    """The module's syntax tree without docstrings or comments: editing documentation does not
    change a module's code version (the tree's text form is that of this Python minor version)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, include_attributes=False)


def _module_file(package_dir: Path, module: str) -> Path | None:
    """The source file of module ``replication.x.y`` under ``package_dir`` (None if not one of ours)."""
    parts = module.split(".")
    if parts[0] != "replication":
        return None
    base = package_dir.joinpath(*parts[1:])
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(path: Path, package_dir: Path) -> set[str]:
    """Modules of the package (not packages) that ``path`` imports anywhere in its code."""
    package = ["replication", *path.relative_to(package_dir).parent.parts]  # the package holding path
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)  # `from pkg import module`
    return {m for m in found if (f := _module_file(package_dir, m)) is not None and f.name != "__init__.py"}


def result_modules(package_dir: Path = PACKAGE_DIR) -> tuple[str, ...]:
    """Paths (relative to the package) of RESULT_ROOTS and every package module they import."""
    seen, todo = set(), list(RESULT_ROOTS)
    while todo:
        mod = todo.pop()
        if mod not in seen:
            seen.add(mod)
            todo.extend(_imports(_module_file(package_dir, mod), package_dir) - seen)
    return tuple(sorted(str(_module_file(package_dir, m).relative_to(package_dir)) for m in seen))


_CODE_VERSIONS: dict[tuple, str] = {}
"""code_version's results, by the package folder and the size and modification time of each of its
source files (computing one parses every result module: about 0.2 s)."""


def _sources_stamp(package_dir: Path) -> tuple:
    return (str(package_dir), tuple(sorted((str(p), st.st_size, st.st_mtime_ns)
                                           for p in package_dir.rglob("*.py") for st in (p.stat(),))))


def code_version(package_dir: Path = PACKAGE_DIR) -> str:
    """sha256 over the code (docstrings and comments excluded) of ``result_modules``; computed once
    per process for as long as no source file of the package changes size or modification time."""
    stamp = _sources_stamp(Path(package_dir))
    if stamp not in _CODE_VERSIONS:
        h = hashlib.sha256()
        for rel in result_modules(package_dir):
            h.update(rel.encode())
            h.update(_code_of((package_dir / rel).read_text()).encode())
        _CODE_VERSIONS[stamp] = h.hexdigest()
    return _CODE_VERSIONS[stamp]


def certificates(repo_dir: Path = REPO_DIR) -> dict[str, Any]:
    """data/certified.json: behavioural fingerprints and the code versions certified to give them
    (see replication.fingerprint); empty if absent or unreadable."""
    try:
        return json.loads((repo_dir / CERTIFICATES).read_text())
    except (OSError, ValueError):
        return {}


def certificates_digest(cert: dict[str, Any]) -> str:
    """The sha256 of a certificates object without its own digest (its JSON as written, keys
    sorted): certify stores it under ``DIGEST_KEY``, so a changed byte anywhere in the file shows."""
    rest = {k: v for k, v in cert.items() if k != DIGEST_KEY}
    return hashlib.sha256(json_text(rest).encode()).hexdigest()


_HEX64, _HEX40 = re.compile(r"[0-9a-f]{64}"), re.compile(r"[0-9a-f]{40}")
_DATE = re.compile(r"\d{4}-\d{2}-\d{2}")


def certificate_problems(path: Path | None = None, data: bytes | None = None) -> list[str]:
    """What makes a certificates file (default: this checkout's data/certified.json) unusable: it
    cannot be read, is not JSON, its digest is not that of the rest, or it lacks the structure
    replication.fingerprint writes (the keys code_versions, platforms and reference_commit; sha256
    digests as 64 hex digits, commits as 40). ``data``: the file's bytes where the caller has read
    them already (``path`` then only names it). One line per problem, each naming the file; empty
    if the file is sound."""
    path = Path(path) if path is not None else REPO_DIR / CERTIFICATES
    try:
        cert = json.loads(data if data is not None else path.read_bytes())
    except FileNotFoundError:
        return [f"{path}: missing (it records the certified code versions)"]
    except (OSError, UnicodeDecodeError, ValueError) as err:
        return [f"{path}: unreadable or not JSON ({type(err).__name__}: {err})"]
    if not isinstance(cert, dict):
        return [f"{path}: corrupt (not a JSON object)"]
    problems = [f"{path}: corrupt (no {key!r})" for key in ("code_versions", "platforms", REFERENCE_COMMIT_KEY, DIGEST_KEY)
                if key not in cert]
    if DIGEST_KEY in cert and cert[DIGEST_KEY] != certificates_digest(cert):
        problems.append(f"{path}: corrupt or edited (its {DIGEST_KEY!r} is not the sha256 of the rest; "
                        "only `python -m replication certify` writes this file)")

    def bad(where: str, value: Any, pattern: re.Pattern | type) -> bool:
        ok = isinstance(value, pattern) if isinstance(pattern, type) else \
            isinstance(value, str) and pattern.fullmatch(value) is not None
        if not ok:
            problems.append(f"{path}: corrupt ({where} is {value!r:.80})")
        return not ok

    if REFERENCE_COMMIT_KEY in cert:
        bad(REFERENCE_COMMIT_KEY, cert[REFERENCE_COMMIT_KEY], _HEX40)
    versions, platforms = cert.get("code_versions", {}), cert.get("platforms", {})
    if not bad("code_versions", versions, dict):
        for cv, entry in versions.items():
            if bad(f"code version {cv!r:.80}", cv, _HEX64) or bad(f"code_versions[{cv[:12]}]", entry, dict):
                continue
            bad(f"code_versions[{cv[:12]}].fingerprint", entry.get("fingerprint"), _HEX64)
            for key, pattern in (("on_commit", _HEX40), ("date", _DATE), ("how", str), ("dirty", bool)):
                if key in entry and entry[key] is not None:
                    bad(f"code_versions[{cv[:12]}].{key}", entry[key], pattern)
    if not bad("platforms", platforms, dict):
        for pid, record in platforms.items():
            if bad(f"platforms[{pid!r:.80}]", record, dict):
                continue
            fps = record.get("fingerprints")
            if not bad(f"platforms[{pid}].fingerprints", fps, dict):
                if not fps:
                    problems.append(f"{path}: corrupt (platforms[{pid}].fingerprints is empty)")
                for family, fp in fps.items():
                    bad(f"platforms[{pid}].fingerprints[{family!r}]", fp, _HEX64)
            for key, pattern in (("platform", dict), ("date", _DATE), ("how", str)):
                if key in record:
                    bad(f"platforms[{pid}].{key}", record[key], pattern)
    return problems


def equivalent_versions(current: str | None = None, repo_dir: Path = REPO_DIR) -> set[str]:
    """Code versions whose runs the code at ``current`` (default: this checkout's) reproduces byte
    for byte: itself, and every certified version when ``current`` is certified too."""
    current = current or code_version()
    certified = set(certificates(repo_dir).get("code_versions", {}))
    return certified if current in certified else {current}


def git_state() -> dict[str, Any]:
    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=REPO_DIR, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    # dirty: a tracked file outside data/ and results/ differs from the commit (finished runs and
    # rebuilt results change those two folders while a plan runs; they hold no code)
    status = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)data", ":(exclude)results")
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def environment() -> dict[str, Any]:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "python": sys.version.split()[0],
        "packages": versions,
        "cpu": cpu_model(),
        "platform": platform.platform(),
    }


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@contextlib.contextmanager
def naming(path: Path):
    """Re-raise an OSError that names no file (a failed write to an open file, a full disk) as one
    naming ``path``, so that its message says where."""
    try:
        yield
    except OSError as err:
        if err.filename is not None:
            raise
        raise OSError(err.errno or errno.EIO, err.strerror or f"write failed ({err})", str(path)) from None


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file beside ``path``, fsync, then rename over it."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with naming(tmp), open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:  # a full disk or a signal: no half-written file is left beside ``path``
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise


def json_text(obj: Any) -> str:
    """The project's JSON form of ``obj``: keys sorted, two-space indent, a final newline (its one
    definition is replication.runconfig.json_bytes, inside the code version: published files use it)."""
    from replication.runconfig import json_bytes

    return json_bytes(obj).decode()


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, json_text(obj).encode())


SEAL_KEY = "sha256"
"""The key of a sealed JSON file (data/mutants.json, data/headroom-behaviour.json) holding the sha256
of the rest of its content, in the project's JSON form."""


def seal_digest(record: dict) -> str:
    return hashlib.sha256(json_text({k: v for k, v in record.items() if k != SEAL_KEY}).encode()).hexdigest()


def write_sealed(path: Path, record: dict) -> dict:
    """Write ``record`` with its own sha256 under SEAL_KEY (replacing any old one); returns what was written."""
    record = {k: v for k, v in record.items() if k != SEAL_KEY}
    record[SEAL_KEY] = seal_digest(record)
    atomic_write_json(path, record)
    return record


def read_sealed(path: Path, remake: str) -> dict:
    """A sealed JSON file's content after checking its sha256; ValueError naming the file and the
    command ``remake`` that makes it again otherwise."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: unreadable ({type(err).__name__}); make it again with `{remake}`") from None
    if not isinstance(record, dict) or record.get(SEAL_KEY) != seal_digest(record):
        raise ValueError(f"{path}: its sha256 does not match its content (damaged or edited); make it again with `{remake}`")
    return record
