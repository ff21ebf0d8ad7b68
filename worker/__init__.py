"""Code that runs on Dask workers: evaluate blocks of grid cells with pgtcore.

The campaign engine (block evaluation into Zarr) arrives with the campaign issue; for now
`worker.demo` runs a small study end to end on this machine.
"""
