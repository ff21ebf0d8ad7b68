"""Service settings, from PGT_* environment variables with embedded defaults.

The cost limits are the operator's: a client can ask for less (`spec.max_cells`) but never
for more than these."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from worker.store import StudyStore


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
    cancel_seconds: float = 30.0  # running blocks of a cancelled study stop within a slice; after this their workers restart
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
    plot_processes: int = 1  # PNG and trajectory rendering, off the request threads
    plot_queue: int = 64  # waiting renders beyond this answer 503 at once
    # -- where stores live: None keeps them under data_root/studies/ (local disk); else an
    # fsspec URL of an object-store prefix (s3://bucket/prefix) with its storage options
    store_url: str | None = None
    store_options: dict = field(default_factory=dict)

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
            cancel_seconds=_num("PGT_CANCEL_SECONDS", 30.0, float, 1.0),
            drain_seconds=_num("PGT_DRAIN_SECONDS", 10.0, float, 0.0),
            dashboard_host=os.environ.get("PGT_DASHBOARD_HOST", "127.0.0.1"),
            max_cells=_num("PGT_MAX_CELLS", 20_000_000, int, 1),
            max_steps_per_cell=_num("PGT_MAX_STEPS_PER_CELL", 30_000_000, int, 1),
            max_total_steps=_num("PGT_MAX_TOTAL_STEPS", 2e12, float, 1),
            max_block_steps=_num("PGT_MAX_BLOCK_STEPS", 5e10, float, 1),
            max_block_memory=_num("PGT_MAX_BLOCK_MEMORY", 512 * 2**20, int, 1),
            max_trajectory_steps=_num("PGT_MAX_TRAJECTORY_STEPS", 30_000_000, int, 1),
            max_body_bytes=_num("PGT_MAX_BODY_BYTES", 1_000_000, int, 1024),
            plot_processes=_num("PGT_PLOT_PROCESSES", max(1, (os.cpu_count() or 2) // 2), int, 1),
            plot_queue=_num("PGT_PLOT_QUEUE", 64, int, 1),
            store_url=(os.environ.get("PGT_STORE_URL") or "").rstrip("/") or None,
            store_options=_options(os.environ.get("PGT_STORE_OPTIONS")),
        )

    def store_path(self, study_id: str) -> Path:
        """The local-disk location (only meaningful without PGT_STORE_URL; use `store`)."""
        return self.data_root / "studies" / f"{study_id}.zarr"

    def store_location(self, study_id: str) -> str:
        if self.store_url:
            return f"{self.store_url}/{study_id}.zarr"
        return str(self.store_path(study_id))

    def store(self, study_id: str) -> StudyStore:
        """The study's store, wherever the operator keeps stores."""
        return StudyStore(self.store_location(study_id), self.store_options or None)

    @property
    def local_stores(self) -> bool:
        return self.store_url is None

    def export_store_options(self) -> None:
        """Make the storage options fsspec's defaults for the store's protocol, in this
        process and (through FSSPEC_<PROTOCOL>) in the processes it starts: the read paths
        (xarray queries, plot processes, LocalCluster workers) open stores by URL alone.
        Tasks sent to a scheduler carry the options explicitly (external workers)."""
        if not self.store_url or not self.store_options:
            return
        import fsspec.config

        protocol = self.store_url.split("://", 1)[0]
        fsspec.config.conf.setdefault(protocol, {}).update(self.store_options)
        os.environ[f"FSSPEC_{protocol.upper()}"] = json.dumps(fsspec.config.conf[protocol])


def _options(raw: str | None) -> dict:
    if not raw:
        return {}
    try:
        value = json.loads(raw)
    except ValueError:
        raise SettingsError("PGT_STORE_OPTIONS: not valid JSON") from None
    if not isinstance(value, dict):
        raise SettingsError("PGT_STORE_OPTIONS: must be a JSON object")
    return value
