"""A compact learned joint forecaster: K joint worlds for every agent from history and lanes."""
