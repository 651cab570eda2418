"""Replication of Zuo's MADDPG deception experiments in a multi-agent particle world."""

__version__ = "2.1.0"


def load_policy(run_dir):
    """The final noise-free policies of a run: a callable from a PettingZoo observation dict to an
    action dict (see ``replication.policy``). Raises ``replication.rundir.RunFileError`` naming the
    file when the run is incomplete or its files disagree with its manifest."""
    from replication.rundir import load_policy as _load

    return _load(run_dir)
