"""Service settings, from PGT_* environment variables with embedded defaults."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Settings:
    data_root: Path  # studies' stores live under data_root/studies/
    database_url: str  # SQLAlchemy URL of the job registry
    scheduler: str | None  # Dask scheduler address; None: an in-process LocalCluster
    workers: int | None  # LocalCluster worker processes (default: all cores)
    max_running: int  # studies computed at once (they share the cluster)
    api_token: str | None  # bearer token required when set

    @classmethod
    def from_env(cls) -> "Settings":
        root = Path(os.environ.get("PGT_DATA_ROOT", "data")).resolve()
        workers = os.environ.get("PGT_WORKERS")
        return cls(
            data_root=root,
            database_url=os.environ.get("PGT_DATABASE_URL", f"sqlite:///{root / 'registry.db'}"),
            scheduler=os.environ.get("PGT_SCHEDULER") or None,
            workers=int(workers) if workers else None,
            max_running=int(os.environ.get("PGT_MAX_RUNNING", "2")),
            api_token=os.environ.get("PGT_API_TOKEN") or None,
        )

    def store_path(self, study_id: str) -> Path:
        return self.data_root / "studies" / f"{study_id}.zarr"
