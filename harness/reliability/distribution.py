"""The declared marginals as one OpenTURNS distribution (independent: the independent copula)."""


def marginal(values):
    """One declared marginal ``(NAME, parameters...)`` (validated by the sweep file's schema)."""
    import openturns as ot

    name, *p = values
    p = [float(v) for v in p]
    if name == "normal":
        return ot.Normal(p[0], p[1])
    if name == "uniform":
        return ot.Uniform(p[0], p[1])
    if name == "truncated_normal":
        return ot.TruncatedNormal(*p)
    if name == "lognormal":
        return ot.LogNormal(p[0], p[1])  # mu_log, sigma_log: the normal's parameters of log(x)
    if name == "triangular":
        return ot.Triangular(*p)
    raise ValueError(f"unknown distribution {name!r}")


def joint(keys, marginals):
    """The input distribution: independent marginals, described by their keys."""
    import openturns as ot

    dist = ot.JointDistribution([marginal(m) for m in marginals])
    dist.setDescription(list(keys))
    return dist
