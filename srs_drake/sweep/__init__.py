"""Parameter sweeps of the perturbation on Dask (issue 11)."""
