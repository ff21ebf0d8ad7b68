"""Service settings, from PGT_* environment variables with embedded defaults.

The cost limits are the operator's: a client can ask for less (`spec.max_cells`) but never
for more than these."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path


class SettingsError(ValueError):
    pass


def _num(name: str, default: float, kind: type = int, minimum: float = 0):
    raw = os.environ.get(name)
    if raw is None or raw == "":
        return kind(default)
    try:
        value = kind(float(raw)) if kind is int else kind(raw)
    except ValueError:
        raise SettingsError(f"{name}={raw!r}: not a number") from None
    if value < minimum:
        raise SettingsError(f"{name}={raw!r}: must be >= {minimum}")
    return value


@dataclass(frozen=True)
class Settings:
    data_root: Path  # studies' stores live under data_root/studies/
    database_url: str  # SQLAlchemy URL of the job registry
    scheduler: str | None  # Dask scheduler address; None: an in-process LocalCluster
    workers: int | None  # LocalCluster worker processes (default: all cores)
    max_running: int  # studies computed at once by this process (they share the cluster)
    api_token: str | None  # bearer token required when set
    # -- ownership and recovery
    lease_seconds: float = 20.0  # a running study whose owner stops renewing is taken over after this
    drain_seconds: float = 10.0  # on SIGTERM: how long running blocks may finish before they are abandoned
    dashboard_host: str = "127.0.0.1"  # the LocalCluster dashboard listens here (no auth of its own)
    # -- cost, per study (operator limits)
    max_cells: int = 20_000_000
    max_steps_per_cell: int = 30_000_000  # worst case: transient budget + record at the most steps per period
    max_total_steps: float = 2e12  # cells * worst-case steps per cell (typical studies use ~1/10 of it)
    max_block_steps: float = 5e10  # one task, worst case
    max_block_memory: int = 512 * 2**20  # estimated bytes of one block's arrays on a worker
    max_trajectory_steps: int = 30_000_000  # worst case of /trajectory: classification budget + periods
    max_body_bytes: int = 1_000_000
    plot_processes: int = 2  # PNG and trajectory rendering, off the request threads
    plot_queue: int = 64  # waiting renders beyond this answer 503 at once

    @classmethod
    def from_env(cls) -> "Settings":
        root = Path(os.environ.get("PGT_DATA_ROOT", "data")).resolve()
        workers = os.environ.get("PGT_WORKERS")
        return cls(
            data_root=root,
            database_url=os.environ.get("PGT_DATABASE_URL", f"sqlite:///{root / 'registry.db'}"),
            scheduler=os.environ.get("PGT_SCHEDULER") or None,
            workers=_num("PGT_WORKERS", 0, int, 1) if workers else None,
            max_running=_num("PGT_MAX_RUNNING", 2, int, 1),
            api_token=os.environ.get("PGT_API_TOKEN") or None,
            lease_seconds=_num("PGT_LEASE_SECONDS", 20.0, float, 1.0),
            drain_seconds=_num("PGT_DRAIN_SECONDS", 10.0, float, 0.0),
            dashboard_host=os.environ.get("PGT_DASHBOARD_HOST", "127.0.0.1"),
            max_cells=_num("PGT_MAX_CELLS", 20_000_000, int, 1),
            max_steps_per_cell=_num("PGT_MAX_STEPS_PER_CELL", 30_000_000, int, 1),
            max_total_steps=_num("PGT_MAX_TOTAL_STEPS", 2e12, float, 1),
            max_block_steps=_num("PGT_MAX_BLOCK_STEPS", 5e10, float, 1),
            max_block_memory=_num("PGT_MAX_BLOCK_MEMORY", 512 * 2**20, int, 1),
            max_trajectory_steps=_num("PGT_MAX_TRAJECTORY_STEPS", 30_000_000, int, 1),
            max_body_bytes=_num("PGT_MAX_BODY_BYTES", 1_000_000, int, 1024),
            plot_processes=_num("PGT_PLOT_PROCESSES", 2, int, 1),
            plot_queue=_num("PGT_PLOT_QUEUE", 64, int, 1),
        )

    def store_path(self, study_id: str) -> Path:
        return self.data_root / "studies" / f"{study_id}.zarr"
