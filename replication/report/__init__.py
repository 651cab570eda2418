"""The report: ``build`` writes results/REPORT.md and results/tables/ (``python -m replication.report``);
``summary`` is the summary at the top of REPORT.md and README.md (``python -m replication.report.summary``)."""
