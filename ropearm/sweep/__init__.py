"""Parameter studies (sweeps) on Dask, local by default."""
