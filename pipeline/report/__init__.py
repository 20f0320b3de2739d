"""What a reader sees: figures, the thesis-style evaluation tables, Rerun recordings and the HTML report."""
