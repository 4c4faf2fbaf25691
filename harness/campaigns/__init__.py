"""Many runs: sweep files and their designs, the executors (local processes, Dask), resumable
campaign runs, their statistics and reports, and the margin baselines of the shipped scenarios."""
