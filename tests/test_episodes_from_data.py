"""The episode figures (notebooks/episodes.py) are drawn from the positions recorded in data/.

Each published run holds ``test_trajectories.json``, written when the run was tested: the positions
of its rendered test episode after the reset and after every step. The notebook draws Figs 2 and 7
and the animations from that record and plays no policy, so results/ depends only on data/.
Re-simulating the episode gives the same frames only on the numeric platform that made data/, so
the comparison with a re-simulation here covers the frame of the reset (step 0), which involves no
policy.
"""

import ast
import json
import sys
from pathlib import Path

import jupytext
import numpy as np

from replication import rundir
from replication.env.render import trajectory_frames
from replication.runfiles import TRAJECTORIES

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
NOTEBOOK = REPO / "notebooks" / "episodes.py"
POLICY_PLAY = {"record_episodes", "render_run", "play", "play_test_episodes", "open_run", "load_policy", "add_test_outputs"}
"""Names of the functions that load or play a trained policy (``replication.rollout.trajectory`` is
left out: the notebook names its recorded episode so; it cannot reach the function without
importing its module, which the test also rules out)."""
POLICY_MODULES = {"replication.evaluate", "replication.rollout"}


def recorded(exp: str) -> dict:
    return json.loads((DATA / exp / TRAJECTORIES).read_text())["episodes"][0]


def test_recorded_episode_gives_26_frames_and_the_reset_frame_of_a_resimulation():
    from replication.evaluate import record_episodes

    trajectory = recorded("main")
    assert trajectory["episode_seed"] == 0
    frames = trajectory_frames(trajectory)
    assert len(frames) == 26
    assert all(f.shape == (600, 600, 3) and f.dtype == np.uint8 for f in frames)
    _, _, played = record_episodes(DATA / "main", 1, 0)
    assert len(played[0]) == len(frames)
    np.testing.assert_array_equal(frames[0], played[0][0])  # step 0: the reset, before any action
    assert not np.array_equal(frames[0], frames[-1])  # the agents move


def test_episodes_notebook_source_neither_imports_nor_calls_policy_play():
    tree = ast.parse(NOTEBOOK.read_text())  # a jupytext percent file is Python; its markdown, comments
    imported, used = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
            used |= {a.name for a in node.names}
        elif isinstance(node, ast.Name):
            used.add(node.id)
        elif isinstance(node, ast.Attribute):
            used.add(node.attr)
    assert not imported & POLICY_MODULES
    assert not used & POLICY_PLAY
    assert {"trajectory_frames", "TRAJECTORIES", "read_config"} <= used


def test_episodes_notebook_draws_both_runs_without_the_policy_modules(monkeypatch, tmp_path):
    """The notebook's first code cell, run with the policy modules unimportable and the loaders of
    a policy raising; its ``episode`` then draws each run's recorded episode."""
    import matplotlib

    matplotlib.use("Agg")
    for name in POLICY_MODULES:
        monkeypatch.setitem(sys.modules, name, None)  # importing it raises ImportError

    def refuse(*args, **kwargs):
        raise AssertionError("the episodes notebook loaded a policy")

    for name in ("open_run", "load_policy"):
        monkeypatch.setattr(rundir, name, refuse)
    monkeypatch.setenv("REPLICATION_DATA", str(DATA))
    monkeypatch.setenv("REPLICATION_RESULTS", str(tmp_path))
    cells = [c.source for c in jupytext.read(NOTEBOOK).cells if c.cell_type == "code"]
    namespace = {}
    with matplotlib.rc_context():
        exec(compile(cells[0], str(NOTEBOOK), "exec"), namespace)
    written = []
    namespace["save_animation"] = lambda frames, path: written.append(path) or path
    for exp in ("main", "control"):
        paths, frames, row, cfg = namespace["episode"](exp)
        log = recorded(exp)["log"]
        assert len(frames) == 26 and cfg.experiment == exp
        assert [row[k] for k in ("T", "Ta", "Tr", "lured")] == [log[k] for k in ("T", "Ta", "Tr", "lured")]
        assert cfg.episodes == rundir.read_config(DATA / exp).episodes
        assert [p.name for p in paths] == [f"{exp}_episode0.gif", f"{exp}_episode0.mp4"]
    assert len(written) == 4
