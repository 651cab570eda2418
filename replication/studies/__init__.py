"""The studies wing: one folder per pre-registered study, each with the same parts.

- ``design.py``: which runs the study makes and in which order (the registry, replication.experiments,
  turns them into experiments and a plan); constants only, importing nothing from the registry;
- ``rules.py``: the pre-registered decision rules as pure functions of numbers already read (no file
  I/O: tests/test_layout.py holds them so), each with a synthetic case in the tests;
- ``report.py``: ``section(view)``, the study's lines of REPORT.md (what data/ holds of it, each test
  once its runs have landed), reading data/ only through the ``DataView`` it is given
  (replication.dataview). The report builder makes one view and adds every study of ``STUDIES``.

The headroom study (paper/headroom.md) is the first to live here; the sensitivity and mechanism
studies (``sensitivity_design.py``, ``sensitivity.py``, ``mechanism.py``, ``mechanism_report.py``)
still live at the package's top level.
"""

from replication.studies.headroom import report as headroom

STUDIES = (headroom,)
"""The studies whose sections REPORT.md carries, in order."""


def _headroom_behaviour(argv: list[str]) -> int:
    from replication.studies.headroom.behaviour import main

    return main(argv)


COMMANDS = {"headroom": {"behaviour": _headroom_behaviour}}
"""study -> command -> function(argv) -> exit status: ``python -m replication study NAME COMMAND``."""
