"""Searching scenario keys for the worst case: the box (space), the optimizer, the falsification campaign, its outputs."""
