"""The study domain on top of pgtcore, in floors that import downwards only
(tests/ops/test_architecture.py holds them):

- `study/`: a spec made a Study (parameters, initial-value layout, units, cost, blocks); no
  I/O, no Dask. `attractors/` beside it: labelling, matching along the scan, events.
- `store/`: the Zarr store of a study (layout, progress, integrity, migration).
- `run/`: the campaign that runs a study's blocks on a Dask cluster, resumably, what runs on
  the workers (blocks, plugins, warm-up), the sampling rounds, the post-processing and the
  orbit continuation. `python -m worker.run.demo` runs a small study without the service.
- `queries/`: what the API and render processes ask of a store; reads it only.
"""
