"""Scenarios, the offline simulator, metrics, plots, bags and the command-line tools."""
