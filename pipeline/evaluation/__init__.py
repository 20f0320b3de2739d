"""Per-trial metrics, statistical tests between methods, the evaluate stage, and the findings: each claim of the thesis with its verdict."""
