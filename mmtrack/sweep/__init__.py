"""Many closed-loop runs: cases, executors (process pool, dask.distributed), results, intervals."""
