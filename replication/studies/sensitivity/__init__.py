"""The sensitivity study (paper/sensitivity.md): design, rules, read, report, cli."""
