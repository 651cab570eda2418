"""The paper's claims (paper/claims.md), judged on our runs: which runs (``design``), the rules
(``rules``, pure), the runs read (``read``), Tables 1-2 (``tables``), the verdicts across seeds
(``seeds``), REPORT.md's parts (``report``) and the command (``cli``)."""
