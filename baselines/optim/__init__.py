"""The optimiser baselines: search spaces, the PSO / CMA-ES ask-tell back-ends, the resumable loop and the pool
that runs evaluations (serial, local processes or dask)."""
