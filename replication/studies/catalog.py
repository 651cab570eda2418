"""The studies of the wing, in the order REPORT.md carries them, and their commands.

Each study is a folder of ``replication.studies`` with ``design.py``, ``rules.py`` (pure),
``read.py`` (where its reading of data/ is more than a few lines), ``report.py`` and ``cli.py``. Its
``report`` module is the study's face to the report builder: ``NAME``, ``brief(view)`` (sentences
near the top of REPORT.md, possibly none) and ``section(view)`` (its section), both given one
``replication.dataview.DataView``; its ``cli`` module's ``COMMANDS`` (command -> function(argv) ->
exit status) are ``python -m replication study NAME COMMAND``.

This module, not the package's ``__init__``, names them: the registry (replication.experiments)
imports the studies' designs, and must not import their report modules with them.
"""

from __future__ import annotations

from replication.studies.claims import cli as claims_cli
from replication.studies.claims import report as claims
from replication.studies.headroom import cli as headroom_cli
from replication.studies.headroom import report as headroom
from replication.studies.mechanism import cli as mechanism_cli
from replication.studies.mechanism import report as mechanism
from replication.studies.sensitivity import cli as sensitivity_cli
from replication.studies.sensitivity import report as sensitivity

STUDIES = (claims, sensitivity, mechanism, headroom)
"""The studies whose sentences and sections REPORT.md carries, in order."""

COMMANDS = {study.NAME: cli.COMMANDS for study, cli in
            ((claims, claims_cli), (sensitivity, sensitivity_cli), (mechanism, mechanism_cli), (headroom, headroom_cli))}
"""study -> command -> function(argv) -> exit status: ``python -m replication study NAME COMMAND``."""
