"""REPORT.md reads in the order of the answer: the summary and the verdicts across seeds first, the
studies' sections next, the seed-0 detail (which the verdicts across seeds supersede) last; it never
points the reader to itself; and its provenance table names every (code version, numeric platform)
pair that made a run in data/, with the right number of runs and certification.

The first tests read the committed results/REPORT.md and data/ (no build: seconds); the last ones
run the provenance table's reader on small synthetic data folders, where a damaged manifest or
certified.json must be refused."""

import hashlib
import json
import re
from collections import Counter
from pathlib import Path

import pytest

from replication.dataview import DataError, DataView
from replication.numerics import platform_id
from replication.provenance import DIGEST_KEY, certificates_digest, json_text
from replication.report import build as B
from replication.report import provenance_table as PT

ROOT = Path(__file__).resolve().parents[1]
REPORT = ROOT / "results" / "REPORT.md"
DATA = ROOT / "data"
STUDY_HEADINGS = ("## Which constants decide the headline claims", "## What raises Tr", "## The headroom study")
"""The first line of the pre-registered studies' sections (replication/studies/*/report.py)."""
SEED_ZERO_HEADINGS = ("Verdicts at seed 0", "Claims", "M1", "S4", "Tables 1 and 2, ours beside the paper")


def headings(text: str) -> list[tuple[int, int, str]]:
    """(line number, level, title) of every Markdown heading."""
    return [(i, len(m[1]), m[2]) for i, line in enumerate(text.splitlines()) if (m := re.match(r"(#+) (.*)", line))]


def test_the_verdicts_across_seeds_come_before_the_studies_and_the_seed_zero_detail_comes_last():
    heads = headings(REPORT.read_text())
    h2 = [(i, t) for i, level, t in heads if level == 2]
    seed0 = [i for i, t in h2 if f"## {t}" == B.SEED_ZERO_HEADING]
    assert len(seed0) == 1, f"no heading {B.SEED_ZERO_HEADING!r}"
    assert h2[-1][0] == seed0[0], f"the seed-0 detail is not the last section: {h2[-1][1]!r} follows it"
    across = [i for i, t in h2 if t.startswith("Verdicts across seeds")]
    assert len(across) == 2 and max(across) < seed0[0]
    studies = [next(i for i, t in h2 if f"## {t}".startswith(s)) for s in STUDY_HEADINGS]
    assert max(across) < min(studies) and max(studies) < seed0[0], "the studies' sections must follow the verdicts across seeds"
    for title in SEED_ZERO_HEADINGS:
        where = [i for i, level, t in heads if t == title or t.startswith(title + ",")]
        assert where and min(where) > seed0[0], f"{title!r} lies outside the seed-0 detail"
        assert all(level > 2 for i, level, t in heads if i in where), f"{title!r} is not a subsection of the seed-0 detail"


def test_the_report_does_not_point_to_itself():
    text = REPORT.read_text()
    assert "REPORT.md" not in text, [line[:120] for line in text.splitlines() if "REPORT.md" in line]


@pytest.mark.parametrize("line, expected", [
    ("each rule and its numbers: `results/REPORT.md`.", "each rule and its numbers: this report."),
    ("Browse it: `results/html/index.html` (offline pages), `results/REPORT.md`. Cite it.",
     "Browse it: `results/html/index.html` (offline pages), this report. Cite it."),
    ("the summary at the top of `results/REPORT.md` gives both.", "the summary at the top of this report gives both."),
    ("see [the rules](results/REPORT.md#claims) and [the report](../REPORT.md)", "see [the rules](#claims) and the report"),
    ("`results/tables/compute.csv` and `results/SUMMARY.md`", "`results/tables/compute.csv` and `results/SUMMARY.md`"),
])
def test_self_links_become_words_or_anchors(line, expected):
    assert B.without_self_links([line]) == [expected]


def test_the_summarys_links_are_rebased_to_results_and_its_self_link_dropped():
    line = ("Browse it: [results/html/index.html](results/html/index.html) or [results/REPORT.md](results/REPORT.md); "
            "rules in [claims](paper/claims.md), [the top](#summary), [a site](https://example.org/x.md).")
    assert B.summary_in_report([line]) == [
        "Browse it: [results/html/index.html](html/index.html) or this report; rules in [claims](../paper/claims.md), "
        "[the top](#summary), [a site](https://example.org/x.md)."]


def manifest_pairs() -> Counter:
    """(code version's first 12 digits, platform id) -> runs, from every manifest in data/ (read
    here directly: the table's reader is what is under test)."""
    pairs = Counter()
    for path in DATA.rglob("manifest.json"):
        m = json.loads(path.read_text())
        p = m["numeric_platform"]
        try:
            pid = platform_id(p)
        except (KeyError, TypeError, AttributeError):
            pid = p.get("id")
        pairs[(m["code_version"][:12], pid)] += 1
    return pairs


def provenance_rows(text: str) -> list[list[str]]:
    section = text.split(PT.PROVENANCE_HEADING, 1)[1].split("\n## ", 1)[0]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in section.splitlines() if line.startswith("| `")]
    assert rows, "the provenance section has no table rows"
    return rows


def test_the_provenance_table_lists_every_code_version_and_numeric_platform_in_data():
    text = REPORT.read_text()
    assert PT.PROVENANCE_HEADING in text, "REPORT.md has no provenance section"
    rows = provenance_rows(text)
    cols = PT.PROVENANCE_COLUMNS
    table = {(r[cols.index("code version")].strip("`"), r[cols.index("platform id")].strip("`")): int(r[cols.index("runs")])
             for r in rows}
    assert table == dict(manifest_pairs())
    assert len({cv for cv, _ in table}) > 1, "data/ holds several code versions"
    certified = json.loads((DATA / "certified.json").read_text())["code_versions"]
    for r in rows:
        cv = r[cols.index("code version")].strip("`")
        full = [c for c in certified if c.startswith(cv)]
        cell = r[cols.index("code version certified")]
        assert cell.startswith("yes") == bool(full), (cv, cell)
        if full:
            assert certified[full[0]]["date"] in cell


# --- the reader, on synthetic data folders ---------------------------------------------------------

PLATFORM = {"arch": "x86_64", "cpu_vendor": "GenuineIntel", "cpu_model": "X", "torch_cpu_capability": "AVX512",
            "blas": "mkl-2024.2", "overrides": {}, "torch": "2.13.0+cpu", "numpy": "2.4.6", "threads": 1}


def write_run(data: Path, rid: str, cv: str, platform: dict, commit: str) -> str:
    """A run folder holding only a manifest; returns the manifest's sha256 (for index.json)."""
    (data / rid).mkdir(parents=True)
    text = json_text({"code_version": cv, "numeric_platform": platform, "experiment": "main", "seed": 1,
                      "git": {"commit": commit, "dirty": False}, "config": {"episodes": 100}, "outputs": {}})
    (data / rid / "manifest.json").write_text(text)
    return hashlib.sha256(text.encode()).hexdigest()


@pytest.fixture
def tiny(tmp_path):
    """Three runs: two at code version a… on one platform, one at b… on an AVX2 platform; a is certified."""
    data = tmp_path / "data"
    avx2 = {**PLATFORM, "torch_cpu_capability": "AVX2", "overrides": {"MKL_CBWR": "AVX2"}}
    index = {"paper/main-s1": write_run(data, "paper/main-s1", "a" * 64, PLATFORM, "1" * 40),
             "paper/main-s2": write_run(data, "paper/main-s2", "a" * 64, PLATFORM, "2" * 40),
             "paper/main-s3": write_run(data, "paper/main-s3", "b" * 64, avx2, "2" * 40)}
    (data / "index.json").write_text(json_text(index))
    cert = {"code_versions": {"a" * 64: {"date": "2026-12-15", "fingerprint": "f" * 64}},
            "platforms": {platform_id(PLATFORM): {"fingerprints": {"main": "e" * 64}}}, "reference_commit": "1" * 40}
    (data / "certified.json").write_text(json_text({**cert, DIGEST_KEY: certificates_digest(cert)}))
    return data


def test_the_reader_counts_each_pair_and_says_what_is_certified(tiny):
    frame = PT.provenance_frame(DataView(tiny))
    assert list(frame.columns) == PT.PROVENANCE_COLUMNS
    rows = {(r["code version"], r["platform id"]): r for r in frame.to_dict("records")}
    a = rows[("`" + "a" * 12 + "`", f"`{platform_id(PLATFORM)}`")]
    assert a["runs"] == 2 and a["code version certified"] == "yes (2026-12-15)" and a["platform recorded"] == "yes"
    assert a["started from"] == "`1111111`, `2222222`" and a["groups of runs"] == "paper family, other seeds (2)"
    b = next(r for (cv, _), r in rows.items() if cv.startswith("`bbb"))
    assert b["runs"] == 1 and b["code version certified"] == "no" and b["platform recorded"] == "no"
    assert b["numeric platform"] == "Intel AVX2 (MKL_CBWR=AVX2)"
    lines = PT.provenance_section(DataView(tiny))
    assert lines[0] == PT.PROVENANCE_HEADING and "3 runs" in "\n".join(lines) and "2 code versions" in "\n".join(lines)


def test_the_reader_refuses_a_manifest_that_differs_from_the_index(tiny):
    path = tiny / "paper/main-s3/manifest.json"
    path.write_text(path.read_text().replace("b" * 64, "a" * 64))  # the run claimed for the certified code
    with pytest.raises(DataError, match="main-s3.*index.json"):
        PT.provenance_frame(DataView(tiny))


def test_the_reader_refuses_an_edited_certified_json(tiny):
    path = tiny / "certified.json"
    cert = json.loads(path.read_text())
    cert["code_versions"]["b" * 64] = cert["code_versions"]["a" * 64]  # certify b by hand
    path.write_text(json_text(cert))
    with pytest.raises(DataError, match="certified.json"):
        PT.provenance_frame(DataView(tiny))


def test_the_reader_refuses_a_certified_json_of_the_wrong_shape(tiny):
    """Its digest recomputed after the edit, so only the structure check can see it."""
    path = tiny / "certified.json"
    cert = json.loads(path.read_text())
    del cert[DIGEST_KEY]
    cert["code_versions"]["a" * 64]["fingerprint"] = "not a digest"
    path.write_text(json_text({**cert, DIGEST_KEY: certificates_digest(cert)}))
    with pytest.raises(DataError, match="certified.json.*fingerprint"):
        PT.provenance_frame(DataView(tiny))
