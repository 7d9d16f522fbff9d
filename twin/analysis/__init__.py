"""Analyses on the string model: modes, stick-slip index, stability maps."""
