"""The declared marginals as one OpenTURNS distribution (independent: the independent copula).

The same distribution a ``[distribution]`` sweep draws from (:mod:`harness.campaigns.sweep`),
so ``harness sweep`` and ``harness estimate --method monte_carlo`` fly the same points."""

from harness.campaigns.sweep import openturns_joint as joint
from harness.campaigns.sweep import openturns_marginal as marginal

__all__ = ["joint", "marginal"]
