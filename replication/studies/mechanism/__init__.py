"""The mechanism and ablation study (paper/mechanism.md): design, rules, read, report, cli."""
