"""The code version covers every published file: derived from the outputs of a traced run.

A short run is trained (stopped at its checkpoint and resumed), tested and published with its
compact log, while a profiler records every call from code outside the result modules (the ones
``replication.provenance.code_version`` hashes) into them. Each published file (but the manifest,
which records provenance: dates, durations, commands) must then hold bytes that a result-module
function returned to such a caller, built only from what result code made: its arguments are
objects of result-module classes, numbers, or values that result code returned (bytes may be the
concatenation, in order, of the strings one result function returned, as the training log is).

What it cannot see: a number chosen outside the code version and passed in (the count of test
episodes, which the manifest records), or a result function called with other arguments of the
same kinds.
"""

import hashlib
import sys
from pathlib import Path

import pytest

from replication import rundir, runfiles
from replication.provenance import PACKAGE_DIR, result_modules

RESULT_FILES = {str(PACKAGE_DIR / rel) for rel in result_modules()}
RESULT_MODULE_NAMES = {"replication." + rel[:-3].replace("/", ".") for rel in result_modules()}


def _digest(value) -> str | None:
    if isinstance(value, str):
        value = value.encode()
    return hashlib.sha256(value).hexdigest() if isinstance(value, bytes) else None


class EntryTracer:
    """Records the calls from outside the result modules into them: (function, arguments, result)."""

    def __init__(self):
        self.returns = []  # (qualname, digest of a bytes/str result, result object, its arguments' kinds)
        self.kept = []  # result objects kept alive, so that their ids stay theirs
        self._open = {}

    def __call__(self, frame, event, arg):
        code = frame.f_code
        if code.co_filename not in RESULT_FILES:
            return
        if event == "call":
            caller = frame.f_back
            if caller is not None and caller.f_code.co_filename not in RESULT_FILES:
                self._open[id(frame)] = [frame.f_locals.get(n) for n in code.co_varnames[: code.co_argcount]]
        elif event == "return" and id(frame) in self._open:
            args = self._open.pop(id(frame))
            parts = [arg]
            if type(arg).__module__ in RESULT_MODULE_NAMES and hasattr(arg, "__dataclass_fields__"):
                parts += [getattr(arg, f) for f in arg.__dataclass_fields__]  # e.g. rollout.TestOutputs
            for part in parts:
                self.kept.append(part)
                self.returns.append((code.co_qualname, _digest(part), id(part), args))

    def made(self, value) -> bool:
        """Whether ``value`` is a result that an entry call returned (the same object, or equal bytes)."""
        d = _digest(value)
        return any(value is kept for kept in self.kept) or (d is not None and any(d == r[1] for r in self.returns))

    def concatenated(self, value: bytes) -> bool:
        """Whether ``value`` is the concatenation of every string one result function returned."""
        by_name = {}
        for name, _, rid, _ in self.returns:
            by_name.setdefault(name, []).append(rid)
        objects = {id(k): k for k in self.kept}
        for name, ids in by_name.items():
            parts = [objects[i] for i in ids]
            if all(isinstance(p, str) for p in parts) and "".join(parts).encode() == value:
                return True
        return False

    def allowed(self, value) -> bool:
        if value is None or isinstance(value, (bool, int, float)):
            return True
        if type(value).__module__ in RESULT_MODULE_NAMES:  # RunConfig, Learner, Policy, EpisodeStats ...
            return True
        if self.made(value):
            return True
        return isinstance(value, bytes) and self.concatenated(value)


@pytest.fixture(scope="module")
def traced_run(tmp_path_factory):
    from replication.fingerprint import run_recipe

    out = tmp_path_factory.mktemp("traced") / "main"
    tracer = EntryTracer()
    sys.setprofile(tracer)
    try:
        run_recipe("main", out, resumed=True)
    finally:
        sys.setprofile(None)
    return out, out.with_name(out.name + "-published"), tracer


def published_outputs(run: Path) -> list[str]:
    manifest = rundir.read_json(run / runfiles.MANIFEST, "manifest")
    return sorted(manifest["outputs"])


def test_the_traced_run_publishes_every_kind_of_output(traced_run):
    run, published, _ = traced_run
    names = set(published_outputs(run)) | set(published_outputs(published))
    assert {runfiles.CONFIG, runfiles.LOG, runfiles.POLICY, runfiles.TEST_LOG, runfiles.TEST_STATS, runfiles.TEST_REACH,
            runfiles.TRAJECTORIES, runfiles.BLOCKS} <= names


@pytest.mark.parametrize("which", ["run", "published"])
def test_every_published_file_is_made_inside_the_code_version(traced_run, which):
    run, published, tracer = traced_run
    folder = run if which == "run" else published
    outside = []
    for name in published_outputs(folder):
        data = (folder / name).read_bytes()
        d = hashlib.sha256(data).hexdigest()
        makers = [(q, args) for q, digest, _, args in tracer.returns if digest == d]
        if not makers:
            outside.append(f"{name}: no result-module function returned its bytes")
        elif not any(all(tracer.allowed(a) for a in args) for _, args in makers):
            outside.append(f"{name}: made by {makers[0][0]} from arguments built outside the result modules")
    assert not outside, "\n".join(outside)
