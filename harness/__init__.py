"""Validation harness for the Roelofsen-Martinoli-Gillet deconfliction law.

Orchestration only: scenario files, the lockstep loop, metrics and the CLI.
The laws live in ``controllers``, the plants in ``aircraft``.

From Python (see ``docs/python-api.md``)::

    from harness import load_scenario, run, sweep, analyse_gains
    result = run("scenarios/paper_head_on.toml", out="runs")
    result.summary.min_margin_m, result.timeseries

The names are imported on first use, so ``import harness`` (and
``harness --help``) load neither JSBSim, Rerun, pandas nor matplotlib.
"""

import importlib

# public name -> the module that defines it
_API = {
    "load_scenario": "harness.config.scenario",
    "run": "harness.api",
    "read_run": "harness.api",
    "sweep": "harness.api",
    "compare": "harness.api",
    "falsify": "harness.api",
    "estimate": "harness.api",
    "analyse_gains": "harness.api",
    "RunResult": "harness.api",
    "SweepResult": "harness.api",
    "CompareResult": "harness.api",
    "FalsifyResult": "harness.api",
    "EstimateResult": "harness.api",
    "read_timeseries": "harness.results.timeseries",
    "plot_run": "harness.plot",
    "Summary": "harness.results.summary",
    "ConfigError": "harness.config.schema",
}

__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'harness' has no attribute {name!r}")


def __dir__():
    return __all__

