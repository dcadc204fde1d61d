"""Operating maps as sweeps on Dask: stick-slip and whirl maps over rpm x WOB (one co-simulation
per grid point, :mod:`drillstring.sweep.engine`) and critical speeds along the drilled depth (one
Campbell diagram per bit depth, :mod:`drillstring.sweep.campbell_sweep`). Results are labelled
xarray datasets stored as Zarr (resumable, :mod:`drillstring.sweep.store`) plus CSV; plots in
:mod:`drillstring.sweep.plots`. Documented in ``docs/sweep.md``.
"""
