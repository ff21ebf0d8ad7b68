"""Service settings, from PGT_* environment variables with embedded defaults.

The cost limits are the operator's: a client can ask for less (`spec.max_cells`) but never
for more than these."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict
from pydantic_settings import SettingsError as _Unparsable

from worker.store import StudyStore


class SettingsError(ValueError):
    """A PGT_* variable that cannot be used, in one line naming it."""


class Settings(BaseSettings):
    """Every field is read from PGT_<FIELD> (PGT_DATA_ROOT, PGT_MAX_CELLS, ...); an empty
    variable is as good as unset; keyword arguments win over the environment (tests)."""

    model_config = SettingsConfigDict(env_prefix="PGT_", env_ignore_empty=True, frozen=True, extra="ignore")

    data_root: Path = Path("data")  # studies' stores live under data_root/studies/ (resolved at start)
    database_url: str = ""  # SQLAlchemy URL of the job registry; default: SQLite under data_root
    scheduler: str | None = None  # Dask scheduler address; None: an in-process LocalCluster
    workers: int | None = Field(default=None, ge=1)  # LocalCluster worker processes (default: all cores)
    max_running: int = Field(default=2, ge=1)  # studies computed at once by this process (they share the cluster)
    api_token: str | None = None  # bearer token required when set
    # -- ownership and recovery
    lease_seconds: float = Field(default=20.0, ge=1.0)  # a running study whose owner stops renewing is taken over after this
    cancel_seconds: float = Field(default=30.0, ge=1.0)  # running blocks of a cancelled study stop within a slice; after this their workers restart
    drain_seconds: float = Field(default=10.0, ge=0.0)  # on SIGTERM: how long running blocks may finish before they are abandoned
    dashboard_host: str = "127.0.0.1"  # the LocalCluster dashboard listens here (no auth of its own)
    # -- cost, per study (operator limits)
    max_cells: int = Field(default=20_000_000, ge=1)
    max_steps_per_cell: int = Field(default=30_000_000, ge=1)  # worst case: transient budget + record at the most steps per period
    max_total_steps: float = Field(default=2e12, ge=1)  # cells * worst-case steps per cell (typical studies use ~1/10 of it)
    max_block_steps: float = Field(default=5e10, ge=1)  # one task, worst case
    max_block_memory: int = Field(default=512 * 2**20, ge=1)  # estimated bytes of one block's arrays on a worker
    max_trajectory_steps: int = Field(default=30_000_000, ge=1)  # worst case of /trajectory: classification budget + periods
    # -- size of what is sent back (operator limits): beyond them a 422 names the limit
    max_trajectory_points: int = Field(default=20_000, ge=16)  # samples of a dense series (decimated to it)
    max_response_values: int = Field(default=2_000_000, ge=1000)  # numbers in one JSON result (~40 MB)
    max_export_bytes: int = Field(default=4 * 2**30, ge=1024)  # one NetCDF export, before compression
    max_body_bytes: int = Field(default=1_000_000, ge=1024)
    # PNG and trajectory rendering, off the request threads
    plot_processes: int = Field(default_factory=lambda: max(1, (os.cpu_count() or 2) // 2), ge=1)
    plot_queue: int = Field(default=64, ge=1)  # waiting renders beyond this answer 503 at once
    # -- where stores live: None keeps them under data_root/studies/ (local disk); else an
    # fsspec URL of an object-store prefix (s3://bucket/prefix) with its storage options (JSON)
    store_url: str | None = None
    store_options: dict[str, Any] = Field(default_factory=dict)

    @field_validator("data_root")
    @classmethod
    def _absolute(cls, v: Path) -> Path:
        return Path(v).resolve()

    @field_validator("store_url")
    @classmethod
    def _prefix(cls, v: str | None) -> str | None:
        return (v or "").rstrip("/") or None

    @field_validator("workers", "max_cells", "max_steps_per_cell", "max_block_memory", "max_trajectory_steps",
                     "max_trajectory_points", "max_response_values", "max_export_bytes",
                     "max_body_bytes", "max_running", "plot_processes", "plot_queue", mode="before")
    @classmethod
    def _whole(cls, v: Any) -> Any:
        # "5e10" and "2.0" are numbers an operator writes: read through float, as a count
        if isinstance(v, str):
            try:
                return int(float(v))
            except ValueError:
                return v  # pydantic names it
        return v

    @model_validator(mode="after")
    def _registry_default(self) -> "Settings":
        if not self.database_url:  # frozen: set once, here
            object.__setattr__(self, "database_url", f"sqlite:///{self.data_root / 'registry.db'}")
        return self

    @classmethod
    def from_env(cls) -> "Settings":
        """The settings of this process's environment; a bad variable is one SettingsError line."""
        try:
            return cls()
        except _Unparsable as err:  # not JSON where JSON is wanted (PGT_STORE_OPTIONS)
            field = re.search(r'field "(\w+)"', str(err))
            raise SettingsError(f"PGT_{field.group(1).upper() if field else '*'}: not valid JSON") from None
        except ValidationError as err:
            e = err.errors()[0]
            name = f"PGT_{str(e['loc'][0]).upper()}" if e.get("loc") else "PGT_*"
            raise SettingsError(f"{name}={os.environ.get(name)!r}: {e['msg']}") from None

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
