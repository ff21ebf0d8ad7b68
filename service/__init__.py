"""The FastAPI service, job registry and campaign orchestration (arrives with the service issue)."""
