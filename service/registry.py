"""The job registry: studies and their state, persisted through SQLAlchemy (SQLite by
default, PostgreSQL by URL). The lifecycle is a small state machine without I/O."""

from __future__ import annotations

import json
import uuid
from datetime import datetime, timezone

from sqlalchemy import JSON, Boolean, DateTime, Integer, String, Text, create_engine, func, select
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, sessionmaker

QUEUED, RUNNING, DONE, FAILED, CANCELLED = "queued", "running", "done", "failed", "cancelled"
STATES = (QUEUED, RUNNING, DONE, FAILED, CANCELLED)
TRANSITIONS = {
    QUEUED: {RUNNING, CANCELLED},
    RUNNING: {DONE, FAILED, CANCELLED, QUEUED},  # QUEUED: re-queued after a service restart
    DONE: set(),
    FAILED: {QUEUED},
    CANCELLED: {QUEUED},
}


class InvalidTransition(ValueError):
    pass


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

    def as_dict(self) -> dict:
        eta = None
        if self.state == RUNNING and self.rate:
            eta = (self.cells_total - self.cells_done) / self.rate
        return {
            "id": self.id, "state": self.state, "priority": self.priority,
            "created_at": _iso(self.created_at), "started_at": _iso(self.started_at),
            "finished_at": _iso(self.finished_at),
            "progress": {"blocks_done": self.blocks_done, "blocks_total": self.blocks_total,
                         "cells_done": self.cells_done, "cells_total": self.cells_total,
                         "fraction": self.cells_done / self.cells_total if self.cells_total else 0.0,
                         "cells_per_second": self.rate, "eta_seconds": eta},
            "error": self.error, "cancel_requested": self.cancel_requested,
        }


def _iso(t: datetime | None) -> str | None:
    if t is None:
        return None
    if t.tzinfo is None:  # SQLite drops the zone
        t = t.replace(tzinfo=timezone.utc)
    return t.isoformat()


class Registry:
    def __init__(self, url: str) -> None:
        kw = {"connect_args": {"check_same_thread": False}} if url.startswith("sqlite") else {}
        self.engine = create_engine(url, **kw)
        Base.metadata.create_all(self.engine)
        self.session = sessionmaker(self.engine, expire_on_commit=False)

    def create(self, spec: dict, *, cells_total: int, blocks_total: int, priority: int = 0,
               key: str | None = None) -> tuple[StudyRecord, bool]:
        """A new queued study, or the existing one submitted with the same key."""
        with self.session.begin() as s:
            if key is not None:
                found = s.scalar(select(StudyRecord).where(StudyRecord.idempotency_key == key))
                if found is not None:
                    return found, False
            rec = StudyRecord(id=uuid.uuid4().hex, idempotency_key=key, spec=json.loads(json.dumps(spec)),
                              state=QUEUED, priority=priority, created_at=now(), cells_total=cells_total,
                              blocks_total=blocks_total)
            s.add(rec)
        return rec, True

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

    def transition(self, study_id: str, new: str, **fields) -> StudyRecord:
        with self.session.begin() as s:
            rec = s.get(StudyRecord, study_id)
            check_transition(rec.state, new)
            rec.state = new
            for k, v in fields.items():
                setattr(rec, k, v)
            return rec

    def update(self, study_id: str, **fields) -> None:
        with self.session.begin() as s:
            rec = s.get(StudyRecord, study_id)
            for k, v in fields.items():
                setattr(rec, k, v)

    def delete(self, study_id: str) -> None:
        with self.session.begin() as s:
            rec = s.get(StudyRecord, study_id)
            if rec is not None:
                s.delete(rec)

    def next_queued(self) -> StudyRecord | None:
        with self.session() as s:
            return s.scalar(select(StudyRecord).where(StudyRecord.state == QUEUED)
                            .order_by(StudyRecord.priority.desc(), StudyRecord.created_at).limit(1))

    def requeue_interrupted(self) -> int:
        """Studies left running by a previous process go back to the queue (they resume)."""
        with self.session.begin() as s:
            rows = s.scalars(select(StudyRecord).where(StudyRecord.state == RUNNING)).all()
            for rec in rows:
                rec.state = QUEUED
            return len(rows)
