"""Rare-event probabilities and risk ratios."""
