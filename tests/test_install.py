"""The install path: environment.lock names the index of torch's CPU build, one place holds that
URL, and `make` stops in one line, before creating anything, under a Python other than 3.11.

The install itself, from PyPI and that index with this machine's pip configuration off, is
`make install-check` (scripts/install-check.sh), which CI runs."""

import importlib.metadata
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

REPO = Path(__file__).resolve().parents[1]
LOCK = REPO / "environment.lock"
TORCH_INDEX = "https://download.pytorch.org/whl/cpu"


def lock_lines() -> list[str]:
    return LOCK.read_text().splitlines()


def test_the_lock_names_the_torch_cpu_index():
    """pip reads index options in a requirements file: `pip install -r environment.lock` finds the
    +cpu build of torch, which PyPI does not serve, without any flag."""
    lines = lock_lines()
    assert f"--extra-index-url {TORCH_INDEX}" in lines
    assert not any(line.startswith("--index-url") for line in lines), "the lock must not replace a reader's own index"
    assert any(re.match(r"torch==\d+\.\d+\.\d+\+cpu \\$", line) for line in lines)


def test_the_index_url_has_one_home_besides_the_lock():
    """The Makefile writes it into the lock (`make lock`); the Dockerfile and install scripts read it
    from the lock."""
    homes = []
    for path in [REPO / "Makefile", REPO / "Dockerfile", *sorted((REPO / "scripts").glob("*")), *sorted((REPO / ".ci").glob("*"))]:
        if path.is_file() and "download.pytorch.org" in path.read_text(errors="replace"):
            homes.append(path.name)
    assert homes == ["Makefile"]


@pytest.fixture
def fake_python(tmp_path):
    """An executable that answers every `-c` query as Python 3.12 would print its version."""
    exe = tmp_path / "python3.12-fake"
    exe.write_text('#!/bin/sh\nif [ "$1" = "-c" ]; then echo 3.12; exit 0; fi\nexit 1\n')
    exe.chmod(0o755)
    return exe


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
@pytest.mark.parametrize("target", ["venv", "test", "deps"])
def test_make_stops_in_one_line_under_another_python(tmp_path, fake_python, target):
    venv = tmp_path / "venv"
    proc = subprocess.run(["make", "--no-print-directory", "-C", str(REPO), f"PYTHON={fake_python}", f"VENV={venv}", target],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    said = [line for line in proc.stderr.splitlines() if not re.match(r"make(\[\d+\])?: \*\*\*", line)]  # make's own line
    assert len(said) == 1, proc.stderr
    assert "needs Python 3.11" in said[0] and "is 3.12" in said[0] and "PYTHON=python3.11" in said[0]
    assert not venv.exists(), "nothing may be created before the check"
    assert proc.stdout == ""


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_names_a_missing_interpreter(tmp_path):
    proc = subprocess.run(["make", "--no-print-directory", "-C", str(REPO), "PYTHON=no-such-python3.11", f"VENV={tmp_path / 'v'}", "venv"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert "no-such-python3.11 is not a working Python" in proc.stderr
    assert not (tmp_path / "v").exists()


def _locked_extras(text: str) -> dict[str, set[str]]:
    """{normalized name: the extras its pins carry} over every `name[extra,...]==version` line."""
    pins = {}
    for m in re.finditer(r"^([A-Za-z0-9_.\-]+)(?:\[([^\]]*)\])?==", text, flags=re.M):
        pins.setdefault(canonicalize_name(m.group(1)), set()).update(e.strip() for e in (m.group(2) or "").split(",") if e.strip())
    return pins


def missing_extras(text: str) -> list[str]:
    """Each extra that an installed, locked package requires of another locked package but the
    lock's pin of that package does not carry. pip 23 (Python 3.11's ensurepip) in --require-hashes
    mode treats `urllib3[socks]` (selenium's requirement) as a second, unpinned requirement unless
    the lock pins `urllib3[socks]==...`, and stops a fresh install; a venv that already holds the
    package never meets the case."""
    pins = _locked_extras(text)
    missing = []
    for dist in importlib.metadata.distributions():
        if canonicalize_name(dist.metadata["Name"]) not in pins:
            continue
        for spec in dist.requires or []:
            req = Requirement(spec)
            name = canonicalize_name(req.name)
            if not req.extras or name not in pins:
                continue
            if req.marker is not None and not req.marker.evaluate({"extra": ""}):
                continue
            for extra in sorted(req.extras - pins[name]):
                missing.append(f"{dist.metadata['Name']} needs {req.name}[{extra}]")
    return sorted(set(missing))


def pins_without_twin(text: str) -> list[str]:
    """Each `name[extras]==version` pin with no plain `name==version` pin of the same hashes beside it."""
    blocks = {}
    for m in re.finditer(r"^([A-Za-z0-9_.\-]+(?:\[[^\]]*\])?==\S+) \\\n((?:    --hash=\S+(?: \\)?\n)+)", text, flags=re.M):
        blocks.setdefault(m.group(1), set()).update(re.findall(r"sha256:[0-9a-f]+", m.group(2)))
    return sorted(pin for pin, hashes in blocks.items()
                  if "[" in pin and blocks.get(re.sub(r"\[[^\]]*\]", "", pin)) != hashes)


def test_the_lock_pins_every_extra_its_packages_require():
    """`make lock` compiles with --no-strip-extras and gives each pin with extras a plain twin
    (scripts/lock_base_pins.py), so that a fresh `pip install --require-hashes -r environment.lock`
    stops neither at selenium's `urllib3[socks]` nor at requests' plain `urllib3`."""
    text = LOCK.read_text()
    assert missing_extras(text) == []
    assert pins_without_twin(text) == []
    assert "urllib3[socks]==2.8.0" in text
    stripped = re.sub(r"^([A-Za-z0-9_.\-]+)\[[^\]]*\]==", r"\1==", text, flags=re.M)
    assert "selenium needs urllib3[socks]" in missing_extras(stripped), "the check must see a stripped lock"
    twinless = re.sub(r"^urllib3==2\.8\.0 \\\n(    --hash=\S+(?: \\)?\n)+", "", text, flags=re.M)
    assert pins_without_twin(twinless) == ["urllib3[socks]==2.8.0"], "the check must see a pin without its twin"
