"""The figures under their old name: service/routes/queries.py still imports `plots` from here.
They live in the `figures` package (figures/); new code imports that."""

from figures import *  # noqa: F401,F403
