"""Sinks: the only modules that import mcap and rerun. Each takes a RunRecord and a target."""
