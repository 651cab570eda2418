"""The code identity: this checkout's code behaves like the code that made data/, on this machine.

The fingerprints are compared with this numeric platform's reference: its record in
data/certified.json, or (on a platform without one) the recipes run here with the reference
commit's own code. The check never skips for the platform."""

import json
from pathlib import Path

import pytest

from replication import fingerprint as F
from replication import provenance as P
from replication import runfiles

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

    made = {platform_id(json.loads(m.read_text())["numeric_platform"]) for m in (REPO / "data").rglob(runfiles.MANIFEST)}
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
    good = F.cache_record("some-other-cpu", "0" * 40, VALID_FPS, [])
    cached.write_text(json.dumps(good))
    assert F.reference("some-other-cpu", cert=cert)[0] == VALID_FPS


VALID_FPS = {**{f: f"{i:064x}" for i, f in enumerate(F.RECIPES)}, "main-blocks": "f" * 64}
POISONED = {
    "an empty object (FP09)": "{}",
    "an empty list (FP10)": "[]",
    "another code's bare fingerprints (FP11)": json.dumps(VALID_FPS),
    "a truncated file (FP12)": json.dumps(F.cache_record("some-other-cpu", "0" * 40, VALID_FPS, []))[:-20],
    "null (FP14)": "null",
    "an edited fingerprint": json.dumps({**F.cache_record("some-other-cpu", "0" * 40, VALID_FPS, []),
                                         "fingerprints": {**VALID_FPS, "main": "e" * 64}}),
    "another platform's record": json.dumps(F.cache_record("another-cpu", "0" * 40, VALID_FPS, [])),
    "another commit's record": json.dumps(F.cache_record("some-other-cpu", "1" * 40, VALID_FPS, [])),
    "a recipe missing": json.dumps(F.cache_record("some-other-cpu", "0" * 40,
                                                  {k: v for k, v in VALID_FPS.items() if k != "control"}, [])),
    "not a digest": json.dumps(F.cache_record("some-other-cpu", "0" * 40, {**VALID_FPS, "main": "ab"}, [])),
}


@pytest.mark.parametrize("case", list(POISONED))
def test_a_poisoned_cache_is_refused_by_name(tmp_path, monkeypatch, case):
    """A cached reference counts only if it says what it is of and its digest fits; otherwise it is
    recomputed (here: impossible, the commit is not in the history) or refused in one line that
    names the file."""
    monkeypatch.setenv(F.CACHE_ENV, str(tmp_path))
    cert = {"platforms": {}, F.REFERENCE_COMMIT_KEY: "0" * 40}
    cached = tmp_path / "fingerprints" / "some-other-cpu" / f"{'0' * 40}.json"
    cached.parent.mkdir(parents=True)
    cached.write_text(POISONED[case])
    with pytest.raises(F.NoReference, match=f"the cached reference {cached} is not used"):
        F.reference("some-other-cpu", compute=False, cert=cert)
    with pytest.raises(F.NoReference, match="git history"):  # it is not trusted: recomputing is the only way on
        F.reference("some-other-cpu", cert=cert)


def test_a_linked_cache_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv(F.CACHE_ENV, str(tmp_path))
    real = tmp_path / "real.json"
    real.write_text(json.dumps(F.cache_record("some-other-cpu", "0" * 40, VALID_FPS, [])))
    cached = tmp_path / "fingerprints" / "some-other-cpu" / f"{'0' * 40}.json"
    cached.parent.mkdir(parents=True)
    cached.symlink_to(real)
    assert F.read_cached(cached, "some-other-cpu", "0" * 40) == (None, "a symbolic link")


def test_a_skipped_recipe_is_named_as_skipped():
    fps = {k: v for k, v in VALID_FPS.items() if k != "defenders-near-targets"}
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "c.json"
        path.write_text(json.dumps(F.cache_record("p", "0" * 40, fps, ["defenders-near-targets"])))
        assert F.read_cached(path, "p", "0" * 40) == (fps, "")


def test_every_published_run_was_made_by_a_certified_code_version():
    for manifest in (REPO / "data").rglob(runfiles.MANIFEST):
        assert json.loads(manifest.read_text())["code_version"] in CERT["code_versions"], manifest


def test_recipes_are_deterministic_and_tell_families_apart(now):
    again = F.fingerprints(["main"])
    assert again["main"] == now["main"]
    assert now[F.RESUMED_KEY] == now["main"]  # a resumed run equals the uninterrupted one
    apart = {k: v for k, v in now.items() if k != F.RESUMED_KEY}
    assert len(set(apart.values())) == len(apart)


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


def test_certify_names_an_unknown_baseline_commit(capsys):
    """FP20: one line and exit 2, before any recipe runs."""
    assert F.certify(baseline_commit="nosuch") == 2
    err = capsys.readouterr().err
    assert err == "certify: --baseline-commit nosuch: no such commit in this checkout's git history\n"


CHANGED_REWARD = """
import sys
from replication.env import rewards
evaluate = rewards.evaluate
def changed(env, geom=None):  # the defenders' distance term times 1.01
    info = evaluate(env, geom)
    term = info["terms"]["defender/distance"]
    info["reward"] = info["reward"] + 0.01 * term
    info["terms"]["defender/distance"] = term * 1.01
    return info
rewards.evaluate = changed
from replication.fingerprint import certify
sys.exit(certify())
"""


@pytest.mark.slow
@pytest.mark.parametrize("poison", ["{}", "bare"])
def test_a_poisoned_cache_cannot_certify_a_changed_reward(tmp_path, poison):
    """FP09/FP11 end to end, in a clone: on a platform with no record (ATEN_CPU_CAPABILITY=default),
    a cache holding {} or the changed code's own fingerprints under the reference commit's name is
    not trusted; the reference is computed with the reference commit's code, and certify refuses."""
    import os
    import subprocess
    import sys

    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "--quiet", "--no-hardlinks", str(REPO), str(clone)], check=True)
    env = {**os.environ, "ATEN_CPU_CAPABILITY": "default", F.CACHE_ENV: str(tmp_path / "cache"), "OMP_NUM_THREADS": "1"}
    pid = subprocess.run([sys.executable, "-c", "from replication.numerics import platform_id; print(platform_id())"],
                         cwd=clone, env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert pid not in CERT["platforms"]
    if poison == "bare":  # the changed code's own fingerprints, as an older cache kept them
        fps = subprocess.run([sys.executable, "-c", CHANGED_REWARD.replace(
            "from replication.fingerprint import certify\nsys.exit(certify())",
            "import json; from replication.fingerprint import fingerprints; print(json.dumps(fingerprints()))")],
            cwd=clone, env=env, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1]
        content = fps
    else:
        content = poison
    cached = tmp_path / "cache" / "fingerprints" / pid / f"{CERT[F.REFERENCE_COMMIT_KEY]}.json"
    cached.parent.mkdir(parents=True)
    cached.write_text(content)
    before = (clone / P.CERTIFICATES).read_bytes()
    proc = subprocess.run([sys.executable, "-c", CHANGED_REWARD], cwd=clone, env=env, capture_output=True, text=True,
                          timeout=1800)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert f"the cached reference {cached} is not used" in proc.stderr
    assert "fingerprints changed on platform" in proc.stderr
    assert (clone / P.CERTIFICATES).read_bytes() == before


def test_a_worktree_that_a_killed_run_left_registered_is_pruned(tmp_path, monkeypatch):
    """FP16: a SIGKILL while the reference is computed leaves git a registered worktree whose
    temporary folder is gone; the next computation unregisters it."""
    import subprocess

    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "--quiet", "--shared", str(REPO), str(clone)], check=True)
    lost = tmp_path / "lost-tree"
    subprocess.run(["git", "worktree", "add", "--detach", str(lost), "HEAD"], cwd=clone, check=True, capture_output=True)
    subprocess.run(["rm", "-rf", str(lost)], check=True)  # what a killed run leaves: the registration only
    listed = lambda: subprocess.run(["git", "worktree", "list", "--porcelain"], cwd=clone, capture_output=True,
                                    text=True).stdout
    assert str(lost) in listed()
    monkeypatch.setattr(F, "REPO_DIR", clone)
    with F.worktree("HEAD") as tree:
        assert (tree / "replication").is_dir()
    assert str(lost) not in listed() and listed().count("worktree ") == 1


def test_a_record_made_before_a_recipe_existed_is_completed_here_never_trusted_alone(tmp_path, monkeypatch):
    """A platform's record that lacks a newer recipe is stale for it: the reference is the record
    plus that recipe run with the reference commit's own code on this machine (cached), or none."""
    monkeypatch.setenv(F.CACHE_ENV, str(tmp_path))
    old = {k: v for k, v in VALID_FPS.items() if k != "buffer-at-capacity"}
    cert = {"platforms": {"some-other-cpu": {"fingerprints": old}}, F.REFERENCE_COMMIT_KEY: "0" * 40}
    assert F.record_lacks(cert["platforms"]["some-other-cpu"]) == ["buffer-at-capacity"]
    with pytest.raises(F.NoReference, match="lacks buffer-at-capacity"):
        F.reference("some-other-cpu", compute=False, cert=cert)
    with pytest.raises(F.NoReference, match="git history"):  # computing it needs the reference commit
        F.reference("some-other-cpu", cert=cert)
    cached = tmp_path / "fingerprints" / "some-other-cpu" / f"{'0' * 40}.json"
    cached.parent.mkdir(parents=True)
    cached.write_text(json.dumps(F.cache_record("some-other-cpu", "0" * 40, VALID_FPS, [])))
    fps, source = F.reference("some-other-cpu", cert=cert)
    assert fps == VALID_FPS and "buffer-at-capacity computed on this machine" in source
    # a cache that disagrees with the record on a recipe the record holds is not this platform's reference
    cached.write_text(json.dumps(F.cache_record("some-other-cpu", "0" * 40, {**VALID_FPS, "main": "e" * 64}, [])))
    with pytest.raises(F.NoReference, match="disagrees with the record"):
        F.reference("some-other-cpu", compute=False, cert=cert)


def test_a_complete_record_is_the_reference():
    cert = {"platforms": {"cpu": {"fingerprints": dict(VALID_FPS)}}, F.REFERENCE_COMMIT_KEY: "0" * 40}
    assert F.reference("cpu", compute=False, cert=cert) == (VALID_FPS, "data/certified.json, platform cpu")
    skipped = {"cpu": {"fingerprints": {k: v for k, v in VALID_FPS.items() if k != "hidden-roles"}, "skipped": ["hidden-roles"]}}
    assert F.reference("cpu", compute=False, cert={**cert, "platforms": skipped})[1] == "data/certified.json, platform cpu"
