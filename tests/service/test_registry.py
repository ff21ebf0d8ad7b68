"""The job registry and the study lifecycle, without Dask or HTTP."""

import pytest

from service.registry import CANCELLED, DONE, QUEUED, RUNNING, InvalidTransition, Registry, check_transition


@pytest.fixture
def registry(tmp_path):
    return Registry(f"sqlite:///{tmp_path / 'r.db'}")


def test_lifecycle_transitions():
    check_transition(QUEUED, RUNNING)
    check_transition(RUNNING, DONE)
    check_transition(RUNNING, QUEUED)  # a restart re-queues
    for old, new in ((DONE, RUNNING), (QUEUED, DONE), (CANCELLED, DONE)):
        with pytest.raises(InvalidTransition):
            check_transition(old, new)


def test_priority_then_age_decides_the_next_study(registry):
    a, _ = registry.create({"n": 1}, cells_total=1, blocks_total=1, priority=0)
    b, _ = registry.create({"n": 2}, cells_total=1, blocks_total=1, priority=5)
    c, _ = registry.create({"n": 3}, cells_total=1, blocks_total=1, priority=5)
    assert registry.next_queued().id == b.id
    registry.transition(b.id, RUNNING)
    assert registry.next_queued().id == c.id
    registry.transition(c.id, RUNNING)
    assert registry.next_queued().id == a.id


def test_idempotency_key_and_restart_requeue(registry, tmp_path):
    a, created = registry.create({"n": 1}, cells_total=10, blocks_total=2, key="k")
    b, again = registry.create({"n": 1}, cells_total=10, blocks_total=2, key="k")
    assert created and not again and a.id == b.id
    registry.transition(a.id, RUNNING)
    reopened = Registry(f"sqlite:///{tmp_path / 'r.db'}")  # a new service process
    assert reopened.requeue_interrupted() == 1
    assert reopened.get(a.id).state == QUEUED
    rows, total = reopened.list(state=QUEUED)
    assert total == 1 and rows[0].id == a.id
