"""What the report computes from data/, one concept per module: ``stats`` (statistics of a set of
episodes, number formats), ``runs`` (the runs of data/ as loaded, by family and seed), ``claims``
(the claim rules and their aggregation across seeds), ``tables`` (Tables 1-2 and compute) and
``sections`` (REPORT.md's sections across seeds). ``replication.report`` writes REPORT.md from them.
"""
