"""The FastAPI service (`app`, `routes/`), its job registry (SQLAlchemy), the orchestrator
that runs queued studies through the campaign engine (`worker.run.campaign`), the figures'
rendering (`render`, over the `figures` package; `plots` is that package under its old
name), settings, and the `pgt` command line (`cli/`)."""
