"""A run's random streams: one ``np.random.SeedSequence(seed)`` spawns them all.

Streams, in spawn order: start states (``env``), exploration and target-policy noise (``noise``, a
torch Generator), replay sampling (``replay``), network initialization (``init``) and test episodes
(``test``). The order is part of every published result: never reorder or insert.
"""

from __future__ import annotations

import numpy as np

STREAMS = ("env", "noise", "replay", "init", "test")


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    return dict(zip(STREAMS, np.random.SeedSequence(seed).spawn(len(STREAMS))))


def int_seed(ss: np.random.SeedSequence) -> int:
    """A non-negative 63-bit integer seed (for torch) drawn from ``ss``."""
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
