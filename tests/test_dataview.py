"""One read-only view of data/: each file read once, and checked against its manifest first."""

import shutil
from pathlib import Path

import pytest

from replication.dataview import DataError, DataView
from replication.runfiles import BLOCKS, TEST_STATS

DATA = Path(__file__).resolve().parents[1] / "data"
RUN = "sensitivity/full-p03-nd0-s0"


def test_each_file_is_read_once_however_often_it_is_asked_for():
    view = DataView(DATA)
    for _ in range(3):
        view.test_stats(RUN), view.compact_log(RUN), view.config(RUN)
    assert view.reads and set(view.reads.values()) == {1}
    assert view.folder("headroom-p03-nd0", 0) == RUN  # the registry's folder of a reused run


@pytest.fixture
def copy(tmp_path):
    shutil.copytree(DATA / RUN, tmp_path / RUN)
    return tmp_path


@pytest.mark.parametrize("name", [TEST_STATS, BLOCKS])
def test_a_changed_byte_is_refused_by_name(copy, name):
    path = copy / RUN / name
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 1
    path.write_bytes(bytes(data))
    view = DataView(copy)
    with pytest.raises(DataError, match=f"{path}: sha256 does not match its manifest"):
        view.raw(RUN, name)


def test_a_file_the_manifest_does_not_list_and_a_folder_without_a_run_are_refused(copy):
    (copy / RUN / "extra.json").write_text("{}")
    view = DataView(copy)
    with pytest.raises(DataError, match="not among the outputs"):
        view.json(RUN, "extra.json")
    with pytest.raises(DataError, match="holds no published run"):
        view.json("sensitivity", TEST_STATS)
    assert not view.has("sensitivity/nosuch-s0")
