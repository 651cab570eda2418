"""The headroom study's command: ``python -m replication study headroom behaviour`` measures what
the defenders do in the study's test episodes (replication.studies.headroom.behaviour; it replays
policies, so torch is imported only when the command runs)."""

from __future__ import annotations


def behaviour(argv: list[str]) -> int:
    from replication.studies.headroom.behaviour import main

    return main(argv)


COMMANDS = {"behaviour": behaviour}
"""``python -m replication study headroom COMMAND [ARGS]``."""
