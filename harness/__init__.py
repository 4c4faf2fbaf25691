"""Validation harness for the Roelofsen-Martinoli-Gillet deconfliction law.

Orchestration only: scenario files, the lockstep loop, metrics and the CLI.
The laws live in ``controllers``, the plants in ``aircraft``.
"""
