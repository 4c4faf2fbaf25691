"""Rare-event probabilities: `harness estimate` (risk ratios are in harness.campaigns.risk)."""
