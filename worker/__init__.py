"""The study domain on top of pgtcore: `study` (a spec made a Study: parameters, initial
values, blocks), `store` (the Zarr store), `sampling`, `attractors` (labelling, continuation,
events), `postprocess` and `queries` (read by the API and render processes too) and
`campaign` (the engine that runs a study's blocks on a Dask cluster, resumably).

What runs on the Dask workers themselves: `blocks` (evaluate and write one block),
`plugins` and `warmup` (compile the kernels once per worker). `python -m worker.demo` runs a
small study without the service.
"""
