"""Service settings, from PGT_* environment variables with embedded defaults.

The cost limits are the operator's: a client can ask for less (`spec.max_cells`) but never
for more than these."""

from __future__ import annotations

import ipaddress
import json
import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import Field, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict
from pydantic_settings import SettingsError as _Unparsable

if TYPE_CHECKING:
    from worker.store import StudyStore


# tokens that deployment templates and examples ship: never a secret (compared lower-case)
WEAK_TOKENS = frozenset({"change-me", "changeme", "change_me", "secret", "password", "token", "pgt", "pgt-study",
                         "admin", "test", "default", "example", "replace-me", "12345678", "xxxxxxxx"})
MIN_TOKEN_LENGTH = 16


def is_loopback(host: str) -> bool:
    """Whether `host` (a listen address or a host name) is this machine's loopback only."""
    host = host.strip().strip("[]")
    if host.lower() in ("localhost", "localhost.localdomain", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a name or 0.0.0.0 / :: (every interface): not loopback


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
    api_token: str | None = None  # bearer token required when set; required off loopback (`exposure_problems`)
    # -- TLS to an external scheduler (PGT_SCHEDULER=tls://...): the CA and this client's
    # certificate and key, PEM files (`python -m service.tls DIR` makes a set); unset, Dask's
    # own configuration (DASK_DISTRIBUTED__COMM__TLS__*) applies. The LocalCluster always runs
    # on TLS with a certificate made at its start (worker.run.campaign.connect).
    tls_ca_file: Path | None = None
    tls_cert: Path | None = None
    tls_key: Path | None = None
    # a tcp:// (plaintext, unauthenticated) scheduler off loopback is refused unless this is set:
    # whoever reaches it runs code on the workers
    insecure_scheduler: bool = False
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

    @field_validator("api_token")
    @classmethod
    def _printable(cls, v: str | None) -> str | None:
        # a token with a newline, a space or a control character can never be sent in an
        # Authorization header: every request would be refused, so refuse the setting instead
        if v is not None and (not v.isprintable() or any(c.isspace() for c in v)):
            raise ValueError("the token must be printable, without spaces or line breaks")
        return v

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
            shown = "(hidden)" if name == "PGT_API_TOKEN" else repr(os.environ.get(name))  # never a secret in a log
            raise SettingsError(f"{name}={shown}: {e['msg']}") from None

    def exposure_problems(self, host: str) -> list[str]:
        """Why this service must not start listening on `host` (none: it may). Off loopback
        (an interface others reach) it needs a bearer token that is not a known placeholder
        and is long enough not to be guessed; a plaintext scheduler must be on loopback too."""
        problems = []
        if not is_loopback(host):
            token = self.api_token or ""
            if not token:
                problems.append(f"listening on {host} (not loopback) without PGT_API_TOKEN: anyone who reaches "
                                 "the port could submit, cancel and delete studies")
            elif token.lower() in WEAK_TOKENS or len(token) < MIN_TOKEN_LENGTH or len(set(token)) < 4:
                problems.append(f"listening on {host} (not loopback) with a weak PGT_API_TOKEN (a placeholder, or "
                                f"shorter than {MIN_TOKEN_LENGTH} characters); make one with "
                                "`python -c \"import secrets; print(secrets.token_urlsafe(32))\"`")
        scheduler = self.scheduler or ""
        if scheduler and "://" in scheduler and scheduler.split("://", 1)[0] != "tls" and not self.insecure_scheduler:
            where = scheduler.split("://", 1)[1].rsplit(":", 1)[0].strip("[]")
            if not is_loopback(where):
                problems.append(f"PGT_SCHEDULER={scheduler} is not TLS and not on loopback: whoever reaches it runs "
                                "code on the workers; use tls:// (docs/campaign.md, \"Deployment\") or set "
                                "PGT_INSECURE_SCHEDULER=true on a network only this service reaches")
        return problems

    def scheduler_security(self) -> Any:
        """The distributed Security for PGT_SCHEDULER: from the PGT_TLS_* files when set,
        else None (Dask's own configuration)."""
        if not (self.tls_ca_file or self.tls_cert or self.tls_key):
            return None
        from distributed.security import Security

        return Security(tls_ca_file=str(self.tls_ca_file) if self.tls_ca_file else None,
                        tls_client_cert=str(self.tls_cert) if self.tls_cert else None,
                        tls_client_key=str(self.tls_key) if self.tls_key else None, require_encryption=True)

    def store_path(self, study_id: str) -> Path:
        """The local-disk location (only meaningful without PGT_STORE_URL; use `store`)."""
        return self.data_root / "studies" / f"{study_id}.zarr"

    def store_location(self, study_id: str) -> str:
        if self.store_url:
            return f"{self.store_url}/{study_id}.zarr"
        return str(self.store_path(study_id))

    def store(self, study_id: str) -> StudyStore:
        """The study's store, wherever the operator keeps stores."""
        # imported here: `python -m service` checks its settings (and may refuse to start)
        # before it imports the store's stack (zarr, Numba)
        from worker.store import StudyStore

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
