"""The job registry: studies and their state, persisted through SQLAlchemy (SQLite by
default, PostgreSQL by URL). The lifecycle is a small state machine without I/O.

Ownership: a running study belongs to one service process (`owner`) for as long as that
process renews its lease (`lease_expires`, seconds since the epoch). Claiming is a single
conditional UPDATE (on PostgreSQL after `SELECT ... FOR UPDATE SKIP LOCKED`), so two
processes on one registry never run the same study; a study whose owner stopped renewing
goes back to the queue once its lease has expired, and only then.
"""

from __future__ import annotations

import json
import time
import uuid
from datetime import datetime, timezone
from typing import Any

from sqlalchemy import (JSON, Boolean, DateTime, Float, Integer, String, Text, create_engine, func, inspect, select,
                        text, update)
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, sessionmaker

QUEUED, RUNNING, DONE, FAILED, CANCELLED = "queued", "running", "done", "failed", "cancelled"
STATES = (QUEUED, RUNNING, DONE, FAILED, CANCELLED)
TRANSITIONS = {
    QUEUED: {RUNNING, CANCELLED},
    RUNNING: {DONE, FAILED, CANCELLED, QUEUED},  # QUEUED: interrupted (stop, lost scheduler, expired lease)
    DONE: {QUEUED},  # resumed by request when its store was found damaged
    FAILED: {QUEUED},  # resumed by request
    CANCELLED: {QUEUED},
}


class InvalidTransition(ValueError):
    pass


class IdempotencyConflict(ValueError):
    """The idempotency key was used before with a different submission (spec or priority)."""

    def __init__(self, study_id: str, what: str = "a different spec") -> None:
        super().__init__(f"the Idempotency-Key was used for study {study_id} with {what}")
        self.study_id = study_id


def check_transition(old: str, new: str) -> None:
    if new not in TRANSITIONS[old]:
        raise InvalidTransition(f"a {old} study cannot become {new}")


def now() -> datetime:
    return datetime.now(timezone.utc)


class Base(DeclarativeBase):
    pass


class StudyRecord(Base):
    __tablename__ = "studies"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    idempotency_key: Mapped[str | None] = mapped_column(String(200), unique=True, nullable=True)
    spec: Mapped[dict] = mapped_column(JSON)
    state: Mapped[str] = mapped_column(String(16), index=True)
    priority: Mapped[int] = mapped_column(Integer, default=0)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, default=False)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    started_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    blocks_done: Mapped[int] = mapped_column(Integer, default=0)
    blocks_total: Mapped[int] = mapped_column(Integer, default=0)
    cells_done: Mapped[int] = mapped_column(Integer, default=0)
    cells_total: Mapped[int] = mapped_column(Integer, default=0)
    rate: Mapped[float | None] = mapped_column(nullable=True)  # cells/s of the current run
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    # epoch seconds, not a DateTime: SQLite drops time zones and comparisons must be exact
    owner: Mapped[str | None] = mapped_column(String(200), nullable=True)
    lease_expires: Mapped[float | None] = mapped_column(Float, nullable=True)
    runs: Mapped[int] = mapped_column(Integer, default=0)  # how many times a process claimed it
    # the campaign's phases, each with its progress, measured rate and ETA (worker.run.activity),
    # as the owner last wrote them: read by the service and the status listener alike
    activity: Mapped[dict | None] = mapped_column(JSON, nullable=True)

    def as_dict(self) -> dict:
        eta = None
        activity = self.activity if isinstance(self.activity, dict) else None
        phases = [p for p in (activity or {}).get("phases") or [] if isinstance(p, dict)]
        current = next((p for p in phases if p.get("name") == (activity or {}).get("phase")), None)
        if self.state == RUNNING and current is not None:
            eta = current.get("eta_seconds")  # the running phase's, from its measured rate
        elif self.state == RUNNING and self.rate:
            eta = (self.cells_total - self.cells_done) / self.rate
        out: dict[str, Any] = {
            "id": self.id, "state": self.state, "priority": self.priority,
            "created_at": _iso(self.created_at), "started_at": _iso(self.started_at),
            "finished_at": _iso(self.finished_at),
            "progress": {"blocks_done": self.blocks_done, "blocks_total": self.blocks_total,
                         "cells_done": self.cells_done, "cells_total": self.cells_total,
                         "fraction": self.cells_done / self.cells_total if self.cells_total else 0.0,
                         "cells_per_second": self.rate, "eta_seconds": eta},
            "error": self.error, "cancel_requested": self.cancel_requested,
            "owner": self.owner, "runs": self.runs or 0,
        }
        if phases:
            out["progress"].update(phase=current, phases=phases)
        return out

    @property
    def version(self) -> str:
        """Changes whenever the stored results can have changed (plot cache key)."""
        return f"{self.state}:{self.cells_done}:{self.runs}:{_iso(self.finished_at)}"


def _iso(t: datetime | None) -> str | None:
    if t is None:
        return None
    if t.tzinfo is None:  # SQLite drops the zone
        t = t.replace(tzinfo=timezone.utc)
    return t.isoformat()


# columns added after the first release: registries created before get them on start
_ADDED_COLUMNS = {"owner": "VARCHAR(200)", "lease_expires": "FLOAT", "runs": "INTEGER DEFAULT 0", "activity": "JSON"}


class Registry:
    def __init__(self, url: str) -> None:
        if url.startswith("sqlite"):
            # timeout: several service processes may share one SQLite file; writers wait
            kw: dict = {"connect_args": {"check_same_thread": False, "timeout": 15}}
        else:
            # a stopped database must fail a request in seconds (503), not hang it
            kw = {"connect_args": {"connect_timeout": 3}, "pool_pre_ping": True}
        self.engine = create_engine(url, **kw)
        self.postgres = self.engine.dialect.name == "postgresql"
        Base.metadata.create_all(self.engine)
        self._migrate()
        self.session = sessionmaker(self.engine, expire_on_commit=False)

    def _migrate(self) -> None:
        have = {c["name"] for c in inspect(self.engine).get_columns("studies")}
        with self.engine.begin() as conn:
            for name, ddl in _ADDED_COLUMNS.items():
                if name not in have:
                    conn.execute(text(f"ALTER TABLE studies ADD COLUMN {name} {ddl}"))

    def ping(self) -> None:
        with self.engine.connect() as conn:
            conn.execute(text("SELECT 1"))

    def create(self, spec: dict, *, cells_total: int, blocks_total: int, priority: int = 0,
               key: str | None = None) -> tuple[StudyRecord, bool]:
        """A new queued study, or the existing one submitted with the same key and spec.
        The insert itself decides (unique key): concurrent submissions with one key create
        one study; the same key with another spec or priority raises IdempotencyConflict."""
        spec = json.loads(json.dumps(spec))
        rec = StudyRecord(id=uuid.uuid4().hex, idempotency_key=key, spec=spec, state=QUEUED, priority=priority,
                          created_at=now(), cells_total=cells_total, blocks_total=blocks_total, runs=0)
        try:
            with self.session.begin() as s:
                s.add(rec)
            return rec, True
        except IntegrityError:
            if key is None:
                raise
        with self.session() as s:
            found = s.scalar(select(StudyRecord).where(StudyRecord.idempotency_key == key))
        if found is None:  # deleted in between: a fresh submission
            return self.create(spec, cells_total=cells_total, blocks_total=blocks_total, priority=priority, key=key)
        if found.spec != spec:
            raise IdempotencyConflict(found.id)
        if (found.priority or 0) != priority:  # a retry is the same request: another priority is another one
            raise IdempotencyConflict(found.id, f"priority {found.priority}, not {priority}")
        return found, False

    def get(self, study_id: str) -> StudyRecord | None:
        with self.session() as s:
            return s.get(StudyRecord, study_id)

    def list(self, state: str | None = None, offset: int = 0, limit: int = 50) -> tuple[list[StudyRecord], int]:
        with self.session() as s:
            q = select(StudyRecord)
            if state:
                q = q.where(StudyRecord.state == state)
            total = s.scalar(select(func.count()).select_from(q.subquery()))
            rows = s.scalars(q.order_by(StudyRecord.created_at).offset(offset).limit(limit)).all()
            return list(rows), int(total or 0)

    def transition(self, study_id: str, new: str, *, owner: str | None = None, **fields) -> StudyRecord:
        """Change the state; with `owner`, only while that process still owns the study
        (a process that lost its lease must not overwrite its successor's state)."""
        with self.session.begin() as s:
            rec = s.get(StudyRecord, study_id, with_for_update=self.postgres)
            if rec is None:
                raise KeyError(study_id)
            if owner is not None and rec.owner != owner:
                raise InvalidTransition(f"study {study_id} is owned by {rec.owner}, not {owner}")
            check_transition(rec.state, new)
            rec.state = new
            if new != RUNNING:  # the owner stays on record (who ran it) but holds nothing
                rec.lease_expires = None
                if new == QUEUED:
                    rec.owner = None
            for k, v in fields.items():
                setattr(rec, k, v)
            return rec

    def update(self, study_id: str, **fields) -> None:
        with self.session.begin() as s:
            rec = s.get(StudyRecord, study_id)
            if rec is None:
                return
            for k, v in fields.items():
                setattr(rec, k, v)

    def delete(self, study_id: str) -> None:
        with self.session.begin() as s:
            rec = s.get(StudyRecord, study_id)
            if rec is not None:
                s.delete(rec)

    def next_queued(self) -> StudyRecord | None:
        with self.session() as s:
            return s.scalar(self._queue().limit(1))

    @staticmethod
    def _queue():
        return (select(StudyRecord).where(StudyRecord.state == QUEUED)
                .order_by(StudyRecord.priority.desc(), StudyRecord.created_at))

    # -- ownership ------------------------------------------------------------------------
    def claim_next(self, owner: str, lease_seconds: float) -> StudyRecord | None:
        """Atomically take the next queued study for `owner`: the UPDATE only matches a row
        that is still queued, so of two processes racing for one study exactly one wins."""
        for _ in range(5):  # lost races on SQLite: try the next candidate
            with self.session.begin() as s:
                q = self._queue().limit(1)
                if self.postgres:
                    q = q.with_for_update(skip_locked=True)
                cand = s.scalar(q)
                if cand is None:
                    return None
                won = s.execute(
                    update(StudyRecord).where(StudyRecord.id == cand.id, StudyRecord.state == QUEUED)
                    .values(state=RUNNING, owner=owner, lease_expires=time.time() + lease_seconds,
                            started_at=now(), error=None, runs=func.coalesce(StudyRecord.runs, 0) + 1,
                            activity=None)  # this run measures its own rates
                    .execution_options(synchronize_session=False)).rowcount  # type: ignore[attr-defined]  # a CursorResult
            if won == 1:
                return self.get(cand.id)
        return None

    def renew(self, study_id: str, owner: str, lease_seconds: float, **fields) -> bool:
        """Heartbeat: extend the lease (and write progress) if `owner` still holds it."""
        with self.session.begin() as s:
            n = s.execute(update(StudyRecord).where(StudyRecord.id == study_id, StudyRecord.owner == owner,
                                                    StudyRecord.state == RUNNING)
                          .values(lease_expires=time.time() + lease_seconds, **fields)
                          .execution_options(synchronize_session=False)).rowcount  # type: ignore[attr-defined]  # a CursorResult
        return n == 1

    def release(self, study_id: str, owner: str, error: str | None = None) -> bool:
        """Give a running study back to the queue (drain, lost scheduler): resumable at once
        by any process, without waiting for the lease to expire."""
        with self.session.begin() as s:
            n = s.execute(update(StudyRecord).where(StudyRecord.id == study_id, StudyRecord.owner == owner,
                                                    StudyRecord.state == RUNNING)
                          .values(state=QUEUED, owner=None, lease_expires=None, error=error)
                          .execution_options(synchronize_session=False)).rowcount  # type: ignore[attr-defined]  # a CursorResult
        return n == 1

    def requeue_expired(self) -> int:
        """Running studies whose owner stopped renewing (killed process) go back to the
        queue; they resume from their stores. Studies with a live lease are left alone."""
        with self.session.begin() as s:
            return s.execute(update(StudyRecord).where(
                StudyRecord.state == RUNNING,
                (StudyRecord.lease_expires.is_(None)) | (StudyRecord.lease_expires < time.time()))
                .values(state=QUEUED, owner=None, lease_expires=None)
                .execution_options(synchronize_session=False)).rowcount  # type: ignore[attr-defined]  # a CursorResult

    def requeue_interrupted(self) -> int:
        """Kept for callers that know no other process shares the registry."""
        return self.requeue_expired()
