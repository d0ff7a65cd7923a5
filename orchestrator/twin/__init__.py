"""The twin: classify a run, predict the bit joint's life from its load history, and report."""
