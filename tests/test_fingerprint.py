"""The code identity: this checkout's code behaves like the code that made data/, on this machine.

The fingerprints are compared with this numeric platform's reference: its record in
data/certified.json, or (on a platform without one) the recipes run here with the reference
commit's own code. The check never skips for the platform."""

import json
from pathlib import Path

import pytest

from replication import fingerprint as F
from replication import rundir as R
from replication import provenance as P

REPO = Path(__file__).resolve().parents[1]
CERT = json.loads((REPO / P.CERTIFICATES).read_text()) if (REPO / P.CERTIFICATES).exists() else {}


@pytest.fixture(scope="module")
def now():
    return F.fingerprints()


def test_this_code_is_certified():
    """A change to the result modules must be certified (`python -m replication certify`) or come
    with a rerun of data/."""
    assert P.code_version() in CERT.get("code_versions", {}), "this code version is not in data/certified.json"


def test_fingerprints_equal_this_platforms_reference(now):
    ref, source = F.reference()
    assert {k: now.get(k) for k in ref} == ref, f"the code no longer reproduces the certified runs here (reference: {source})"


def test_the_platform_that_made_data_has_a_record_and_the_reference_commit_exists():
    from replication.numerics import platform_id

    made = {platform_id(json.loads(m.read_text())["numeric_platform"]) for m in (REPO / "data").rglob(R.MANIFEST)}
    assert made <= set(CERT["platforms"]), made - set(CERT["platforms"])
    assert len(CERT[F.REFERENCE_COMMIT_KEY]) == 40


def test_a_platform_without_a_record_uses_a_cached_reference_or_says_why_it_has_none(tmp_path, monkeypatch):
    monkeypatch.setenv(F.CACHE_ENV, str(tmp_path))
    cert = {"platforms": {}, F.REFERENCE_COMMIT_KEY: "0" * 40}
    with pytest.raises(F.NoReference, match="git history"):  # a commit this history lacks, as in a tarball
        F.reference("some-other-cpu", cert=cert)
    with pytest.raises(F.NoReference, match="recorded or cached"):
        F.reference("some-other-cpu", compute=False, cert=cert)
    cached = tmp_path / "fingerprints" / "some-other-cpu" / f"{'0' * 40}.json"
    cached.parent.mkdir(parents=True)
    cached.write_text(json.dumps({"main": "ab"}))
    assert F.reference("some-other-cpu", cert=cert)[0] == {"main": "ab"}


def test_every_published_run_was_made_by_a_certified_code_version():
    for manifest in (REPO / "data").rglob(R.MANIFEST):
        assert json.loads(manifest.read_text())["code_version"] in CERT["code_versions"], manifest


def test_recipes_are_deterministic_and_tell_families_apart(now):
    again = F.fingerprints(["main"])
    assert again["main"] == now["main"]
    assert len(set(now.values())) == len(now)


def sealed(cert: dict) -> str:
    """A certificates file's text as certify writes it (with its digest)."""
    return P.json_text({**cert, P.DIGEST_KEY: P.certificates_digest(cert)})


@pytest.fixture
def fake_checkout(monkeypatch, tmp_path, now):
    """certify pointed at a checkout in tmp_path whose certificate records ``now`` but for main."""
    (tmp_path / "data").mkdir()
    from replication.numerics import platform_id

    old = "a" * 64
    (tmp_path / P.CERTIFICATES).write_text(sealed({
        "platforms": {platform_id(): {"fingerprints": {**now, "main": "0" * 64}}},
        "code_versions": {old: {"fingerprint": "b" * 64}}, F.REFERENCE_COMMIT_KEY: "0" * 40}))
    monkeypatch.setattr(F, "REPO_DIR", tmp_path)
    monkeypatch.setattr(F, "certificates", lambda: P.certificates(tmp_path))
    monkeypatch.setattr(F, "fingerprints", lambda families=None: dict(now))
    return tmp_path / P.CERTIFICATES, old


def test_certify_refuses_when_a_fingerprint_changes(fake_checkout, capsys):
    path, old = fake_checkout
    assert F.certify() == 1
    assert "fingerprints changed" in capsys.readouterr().err
    assert old in json.loads(path.read_text())["code_versions"]
    assert F.certify(reset=True) == 0
    versions = json.loads(path.read_text())["code_versions"]
    assert list(versions) == [P.code_version()] and not P.certificate_problems(path)


def test_certify_refuses_an_edited_certificate_instead_of_sealing_it(fake_checkout, capsys):
    path, old = fake_checkout
    edited = path.read_text().replace("b" * 64, "c" * 64)  # still well formed; the digest no longer fits
    path.write_text(edited)
    assert F.certify() == 1
    assert "corrupt or edited" in capsys.readouterr().err and path.read_text() == edited


def test_a_checkout_is_dirty_when_its_code_differs_not_when_data_or_results_do(tmp_path, monkeypatch):
    import subprocess

    from replication import provenance

    git = lambda *a: subprocess.run(["git", *a], cwd=tmp_path, check=True, capture_output=True)  # noqa: E731
    git("init", "-q")
    for name in ("data/index.json", "results/REPORT.md", "replication/learner.py"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("0\n")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x")
    monkeypatch.setattr(provenance, "REPO_DIR", tmp_path)
    assert provenance.git_state()["dirty"] is False
    (tmp_path / "data/index.json").write_text("1\n")  # a run landed
    (tmp_path / "results/REPORT.md").write_text("1\n")  # results rebuilt
    assert provenance.git_state()["dirty"] is False
    (tmp_path / "replication/learner.py").write_text("1\n")
    assert provenance.git_state()["dirty"] is True
