"""The FastAPI service (`app`, `routes/`), its job registry (SQLAlchemy), the orchestrator
that runs queued studies through the campaign engine (`worker.run.campaign`), the figures
(`plots`, `render`), settings, and the `pgt` command line (`cli/`)."""
