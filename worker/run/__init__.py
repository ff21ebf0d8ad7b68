"""The run floor of worker/: the campaign that runs a study's blocks on a Dask cluster,
resumably (`campaign`), what runs on the Dask workers (`blocks`: evaluate and write one block;
`plugins` and `warmup`: the kernels compiled once per worker), the rounds of sampled initial
values (`rounds`), the post-processing of a finished grid (`postprocess`: labels, fractions,
events) and the orbit continuation of a study (`orbit_continuation`). `python -m
worker.run.demo` runs a small study without the service or a cluster.

Dask pickles the functions it runs by their module path (worker.run.blocks.evaluate_block,
...): the client and the workers run the same checkout."""

from ..study import register_section_check
from . import orbit_continuation

# the orbit continuation's model-level check, next to the computation it checks for
register_section_check("orbit_continuation", orbit_continuation.validate)
