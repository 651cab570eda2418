"""The headroom study (paper/headroom.md): ``design`` (its runs) and ``rules`` (its decisions)."""
