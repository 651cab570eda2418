"""Where a result came from: code version, git state, packages, machine; sha256 and atomic writes."""

from __future__ import annotations

import ast
import hashlib
import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent
# The modules whose code decides what a run computes (training and its test episodes). A run's
# checkpoint and manifest carry their hash; a change to any of them makes earlier runs stale.
RESULT_MODULES = (
    "env/config.py", "env/world.py", "env/rewards.py", "maddpg.py", "buffer.py", "train.py",
    "experiments.py", "evaluate.py", "policy.py",
)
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


def code_version() -> str:
    """sha256 over the code (docstrings and comments excluded) of RESULT_MODULES."""
    h = hashlib.sha256()
    for rel in RESULT_MODULES:
        h.update(rel.encode())
        h.update(_code_of((PACKAGE_DIR / rel).read_text()).encode())
    return h.hexdigest()


def git_state() -> dict[str, Any]:
    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=REPO_DIR, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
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


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file beside ``path``, fsync, then rename over it."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())
