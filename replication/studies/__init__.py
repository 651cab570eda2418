"""The studies wing: one folder per pre-registered study, each with the same parts.

- ``design.py``: which runs the study makes and in which order (the registry, replication.experiments,
  turns them into experiments and a plan); constants and the study's recorded decisions
  (replication.decision), importing nothing from the registry;
- ``rules.py``: the pre-registered decision rules as pure functions of numbers already read (no file
  I/O: tests/test_layout.py holds them so), each with a synthetic case in the tests;
- ``read.py``: the study's runs read from data/, through the ``DataView`` it is given;
- ``report.py``: ``NAME``, ``brief(view)`` and ``section(view)``, the study's lines of REPORT.md;
- ``cli.py``: ``COMMANDS``, run as ``python -m replication study NAME COMMAND``.

``catalog`` lists them (``STUDIES``, ``COMMANDS``); the report builder makes one view and hands it
to every study. The studies: ``sensitivity`` (paper/sensitivity.md), ``mechanism``
(paper/mechanism.md) and ``headroom`` (paper/headroom.md).
"""
