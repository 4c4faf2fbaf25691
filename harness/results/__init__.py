"""What a run reports: the typed summary and its JSON codec, how it is built from the monitors,
judged against [expect], shown on the console, and checked for step convergence."""
