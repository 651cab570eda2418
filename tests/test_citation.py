"""Citation metadata says what the archive is: CITATION.cff validates against CFF 1.2.0; its version
and date are the newest entry of CHANGELOG.md, dated no earlier than the last runs of the finished
studies; its abstract states the verdict; it references the replicated paper and says which of the
paper's details the archive does not know, leaving them out; .zenodo.json is what `make zenodo`
(cffconvert, then scripts/zenodo_json.py) makes from it and names both licences: MIT for the code,
CC-BY-4.0 for data/ and results/.

Each check is a function that returns its problems: the tests run it on the archive's files, and
once on a tampered copy, which it must catch."""

import copy
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
PAPER_TITLE = "A Deep Reinforcement Learning Method based on Deterministic Policy Gradient for Multi-Agent Cooperative Competition"
TITLE = "Replication of Zuo: MADDPG deception tactics in a multi-agent particle world"
UNKNOWN = {"year": ("year",), "volume": ("volume",), "issue": ("issue",), "pages": ("start", "end", "pages"), "DOI": ("doi",)}
"""The paper's details the archive does not know -> the CFF reference keys that would hold them."""
FINISHED_STUDIES = ("data/sensitivity", "data/mechanism", "data/headroom")
"""Where the runs of the finished studies (sensitivity, mechanism, headroom) are published."""
RELEASE = re.compile(r"^## \[(\d+\.\d+\.\d+)\] - (\d{4}-\d{2}-\d{2})\s*$", re.M)


def cffconvert() -> str:
    """cffconvert from build/tools (where `make test` installs it), the environment, or PATH."""
    for local in (REPO / "build" / "tools" / "bin" / "cffconvert", Path(sys.executable).parent / "cffconvert"):
        if local.exists():
            return str(local)
    found = shutil.which("cffconvert")
    if not found:
        pytest.fail("cffconvert is not installed: `make test` installs it into build/tools (see the Makefile)")
    return found


def load_cff(root: Path = REPO) -> dict:
    return yaml.safe_load((root / "CITATION.cff").read_text())


# --- the checks -----------------------------------------------------------------------------------

def changelog_problems(cff: dict, changelog: str) -> list[str]:
    """CITATION.cff's version and date-released against the newest release of CHANGELOG.md."""
    releases = RELEASE.findall(changelog)
    if not releases:
        return ["CHANGELOG.md has no release heading of the form '## [X.Y.Z] - YYYY-MM-DD'"]
    version, date = releases[0]
    problems = []
    if str(cff.get("version")) != version:
        problems.append(f"CITATION.cff version {cff.get('version')} is not the changelog's newest, {version}")
    if str(cff.get("date-released")) != date:
        problems.append(f"CITATION.cff date-released {cff.get('date-released')} is not the changelog's {date}")
    dates = [d for _, d in releases]
    if dates != sorted(dates, reverse=True):
        problems.append("CHANGELOG.md's releases are not newest first")
    return problems


def last_study_run_date(root: Path = REPO) -> str | None:
    """The date of the last commit that added runs of a finished study (manifests record no date,
    so git dates them); None outside a git checkout."""
    try:
        proc = subprocess.run(["git", "log", "-1", "--format=%cs", "--", *FINISHED_STUDIES], cwd=root,
                              capture_output=True, text=True, timeout=60)
    except OSError:
        return None
    return (proc.stdout.strip() or None) if proc.returncode == 0 else None


def release_date_problems(cff: dict, last_run: str) -> list[str]:
    released = str(cff.get("date-released"))
    return [] if released >= last_run else [f"date-released {released} comes before the finished studies' last runs ({last_run})"]


def abstract_problems(cff: dict) -> list[str]:
    abstract = str(cff.get("abstract") or "").strip()
    return [] if abstract else ["CITATION.cff has no abstract"]


def reference_problems(cff: dict) -> list[str]:
    """The replicated paper among the references, its unknown details said to be unknown in its
    notes and absent from its fields."""
    refs = [r for r in cff.get("references") or [] if r.get("title") == PAPER_TITLE]
    if not refs:
        return ["CITATION.cff does not reference the replicated paper"]
    ref, problems = refs[0], []
    if ref.get("type") != "article" or ref.get("journal") != "Control Engineering and Applied Informatics":
        problems.append("the paper's reference is not an article in Control Engineering and Applied Informatics")
    if {"family-names": "Zuo", "given-names": "Xuan"} not in ref.get("authors", []):
        problems.append("the paper's reference does not name Xuan Zuo")
    notes = str(ref.get("notes") or "")
    if "unknown" not in notes.lower():
        problems.append("the paper's reference has no note saying which of its details are unknown")
    for what, keys in UNKNOWN.items():
        if what.lower() not in notes.lower():
            problems.append(f"the paper's reference does not say that its {what} {'are' if what == 'pages' else 'is'} unknown")
        problems += [f"the paper's reference gives a {key} ({ref[key]!r}), which the archive does not know"
                     for key in keys if key in ref]
    return problems


def generated_zenodo(root: Path) -> dict:
    """What `make zenodo` writes for the CITATION.cff and LICENSE-data in ``root``."""
    proc = subprocess.run([sys.executable, str(REPO / "scripts" / "zenodo_json.py"), "--cff", str(root / "CITATION.cff"),
                           "--data-licence", str(root / "LICENSE-data"), "--cffconvert", cffconvert()],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads(proc.stdout)


def zenodo_problems(root: Path = REPO) -> list[str]:
    """.zenodo.json against what the generator makes, and the licences it names."""
    meta = json.loads((root / ".zenodo.json").read_text())
    problems = [] if meta == generated_zenodo(root) else [".zenodo.json is not what `make zenodo` makes from CITATION.cff"]
    data = re.search(r"SPDX-License-Identifier:\s*([A-Za-z0-9.+-]+)", (root / "LICENSE-data").read_text())
    if meta.get("license") != "MIT":
        problems.append(f".zenodo.json's licence is {meta.get('license')!r}, not the code's MIT")
    notes = str(meta.get("notes") or "")
    for licence in ("MIT", data.group(1).rstrip(".") if data else "the data licence (LICENSE-data states no SPDX id)"):
        if licence not in notes:
            problems.append(f".zenodo.json's notes do not name {licence}")
    if meta.get("version") != str(load_cff(root)["version"]) or meta.get("title") != TITLE:
        problems.append(".zenodo.json's title or version is not CITATION.cff's")
    return problems


# --- on the archive's files -----------------------------------------------------------------------

def test_citation_cff_validates():
    proc = subprocess.run([cffconvert(), "--validate", "-i", str(REPO / "CITATION.cff")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = (proc.stdout + proc.stderr).lower()
    assert "are valid according to schema" in out and "invalid" not in out, out


def test_citation_cff_names_the_archive_and_its_licence():
    cff = load_cff()
    assert cff["title"] == TITLE and cff["type"] == "software" and cff["license"] == "MIT"
    assert cff["authors"] == [{"name": "The replication archive authors"}]
    assert "LICENSE-data" in cff["message"] and "CC-BY-4.0" in cff["message"]


def test_the_version_and_date_are_the_changelogs_newest_release():
    assert changelog_problems(load_cff(), (REPO / "CHANGELOG.md").read_text()) == []


def test_the_release_is_dated_after_the_finished_studies_last_runs():
    last = last_study_run_date()
    if last is None:
        pytest.skip("not a git checkout: the runs' dates come from git")
    assert release_date_problems(load_cff(), last) == []


def test_the_abstract_is_there():
    assert abstract_problems(load_cff()) == []


def test_the_paper_is_referenced_with_its_unknown_details_said_to_be_unknown():
    assert reference_problems(load_cff()) == []


def test_zenodo_json_is_made_from_the_cff_and_names_both_licences():
    assert zenodo_problems() == [], "run `make zenodo`"


def test_license_is_mit_for_the_code_and_cc_by_for_the_data():
    text = (REPO / "LICENSE").read_text()
    assert text.startswith("MIT License")
    assert "Copyright (c) 2026 The replication archive authors" in text
    data = (REPO / "LICENSE-data").read_text()
    assert "CC-BY-4.0" in data and "data/" in data and "results/" in data


# --- each check catches a tampered copy -----------------------------------------------------------

def tampered(change) -> dict:
    cff = copy.deepcopy(load_cff())
    change(cff)
    return cff


def paper_ref(cff: dict) -> dict:
    return next(r for r in cff["references"] if r.get("title") == PAPER_TITLE)


def test_the_changelog_check_catches_a_version_or_date_that_is_not_the_newest_release():
    changelog = (REPO / "CHANGELOG.md").read_text()
    assert changelog_problems(tampered(lambda c: c.update(version="1.0.0")), changelog)
    assert changelog_problems(tampered(lambda c: c.update({"date-released": "2026-12-14"})), changelog)
    newest = RELEASE.findall(changelog)[0][0]
    assert changelog_problems(load_cff(), changelog.replace(f"## [{newest}]", f"## {newest}", 1))  # newest entry unreadable


def test_the_date_check_catches_a_release_before_the_last_runs():
    assert release_date_problems(tampered(lambda c: c.update({"date-released": "2026-12-19"})), "2026-12-20")


def test_the_abstract_check_catches_an_empty_abstract():
    assert abstract_problems(tampered(lambda c: c.update(abstract="  ")))


def test_the_reference_check_catches_a_missing_note_or_an_invented_detail():
    assert reference_problems(tampered(lambda c: paper_ref(c).pop("notes")))
    assert reference_problems(tampered(lambda c: paper_ref(c).update(year=2021)))
    assert reference_problems(tampered(lambda c: paper_ref(c).update(notes="Volume and DOI are unknown.")))
    assert reference_problems(tampered(lambda c: c.update(references=[])))


@pytest.fixture
def copy_root(tmp_path):
    """A copy of the citation files, to tamper with."""
    for name in ("CITATION.cff", ".zenodo.json", "LICENSE-data"):
        shutil.copy(REPO / name, tmp_path / name)
    return tmp_path


def test_the_zenodo_check_catches_a_hand_edit_and_a_missing_data_licence(copy_root):
    assert zenodo_problems(copy_root) == []
    path = copy_root / ".zenodo.json"
    meta = json.loads(path.read_text())
    path.write_text(json.dumps({**meta, "version": "9.9.9"}, indent=2))
    assert any("not what `make zenodo` makes" in p for p in zenodo_problems(copy_root))
    path.write_text(json.dumps({**meta, "notes": "Code under MIT."}, indent=2))
    assert any("do not name CC-BY-4.0" in p for p in zenodo_problems(copy_root))
    path.write_text(json.dumps({**meta, "license": {"id": "MIT"}}, indent=2))
    assert any("licence is" in p for p in zenodo_problems(copy_root))


def test_the_package_version_is_the_citations():
    import re
    import tomllib

    import replication

    root = Path(__file__).resolve().parents[1]
    cff = re.search(r"^version: *(\S+)", (root / "CITATION.cff").read_text(), re.M).group(1)
    pyproject = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
    assert cff == pyproject == replication.__version__
