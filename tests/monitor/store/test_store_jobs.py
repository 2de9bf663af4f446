"""Jobs in the store, on SQLite and PostgreSQL: one claim per job even with runners racing, leases that expire
and are reclaimed (the old holder then writes nothing), cancel, requeue, and the attempts limit."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
from datetime import timedelta

import pytest
import sqlalchemy as sa

from monitor.store import db, jobs
from monitor.store.tables import JobRow

pytestmark = pytest.mark.db


def _submit(store, n=1) -> list[str]:
    with store.begin() as s:
        return [jobs.submit(s, "dataset", {"dataset": {"points": k + 1}}).id for k in range(n)]


def _job(store, job_id) -> JobRow:
    with store() as s:
        return jobs.get(s, job_id)


def test_claim_heartbeat_finish(store):
    [job_id] = _submit(store)
    assert jobs.claim(store, "a", 30.0).id == job_id
    assert jobs.claim(store, "b", 30.0) is None  # held
    assert jobs.heartbeat(store, job_id, "a", 30.0, progress=0.5, log_tail="x" * 5000) is False
    j = _job(store, job_id)
    assert (j.state, j.progress, len(j.log_tail), j.attempts, j.lease_owner) == ("running", 0.5, 4000, 1, "a")
    assert j.lease_expires_at > j.heartbeat_at
    assert jobs.finish(store, job_id, "a", "succeeded", result={"dataset_id": "d"})
    j = _job(store, job_id)
    assert (j.state, j.progress, j.result, j.lease_owner) == ("succeeded", 1.0, {"dataset_id": "d"}, None)
    assert j.finished_at >= j.started_at
    with store() as s:
        assert jobs.counts(s) == {"succeeded": 1}


def test_two_runners_racing_claim_each_job_exactly_once(store_url, store):
    ids = _submit(store, 24)
    claimed: dict[str, list[str]] = {}
    start = threading.Barrier(4)

    def runner(name: str) -> None:
        engine = db.engine_for(store_url)  # each runner its own engine and connections, as separate processes
        sessions = db.sessions(engine)
        start.wait()
        while (c := jobs.claim(sessions, name, 30.0)) is not None:
            claimed.setdefault(c.id, []).append(name)
        engine.dispose()

    threads = [threading.Thread(target=runner, args=(f"r{k}",)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert sorted(claimed) == sorted(ids)
    assert all(len(owners) == 1 for owners in claimed.values()), claimed
    print(f"claims per runner: {sorted(sum((o for o in claimed.values()), []))}")
    with store() as s:
        assert {j.attempts for j in jobs.list_jobs(s)} == {1}


def _expire(store, job_id) -> None:
    with store.begin() as s:
        s.execute(sa.update(JobRow).where(JobRow.id == job_id)
                  .values(lease_expires_at=db.utc_now() - timedelta(seconds=1)))


def test_an_expired_lease_is_reclaimed_and_the_old_holder_writes_nothing(store):
    [job_id] = _submit(store)
    jobs.claim(store, "a", 30.0)
    _expire(store, job_id)
    c = jobs.claim(store, "b", 30.0)
    assert (c.id, c.attempts) == (job_id, 2)
    assert jobs.heartbeat(store, job_id, "a", 30.0, progress=0.9) is None
    assert not jobs.finish(store, job_id, "a", "failed", error="late")
    j = _job(store, job_id)
    assert (j.state, j.lease_owner, j.progress, j.error) == ("running", "b", 0.0, None)


def test_a_job_interrupted_too_often_fails_with_the_reason(store):
    [job_id] = _submit(store)
    for _ in range(jobs.MAX_ATTEMPTS):
        assert jobs.claim(store, "a", 30.0) is not None
        _expire(store, job_id)
    assert jobs.claim(store, "a", 30.0) is None
    j = _job(store, job_id)
    assert j.state == "failed" and f"interrupted {jobs.MAX_ATTEMPTS} times" in j.error and j.lease_owner is None


def test_a_dead_local_owner_is_released_at_once(store):
    job_id, remote = _submit(store, 2)
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    jobs.claim(store, f"{socket.gethostname()}:{proc.stdout.strip()}:deadbeef", 300.0)  # a process that ended
    jobs.claim(store, "another-host:1:x", 300.0)  # another host's processes are never judged from here
    assert jobs.release_dead(store) == 1
    assert jobs.claim(store, "b", 30.0).id == job_id
    assert _job(store, remote).lease_owner == "another-host:1:x"


def test_requeue_gives_the_job_back_without_counting_the_claim(store):
    [job_id] = _submit(store)
    jobs.claim(store, "a", 30.0)
    assert jobs.requeue(store, job_id, "a", log_tail="stopped")
    j = _job(store, job_id)
    assert (j.state, j.attempts, j.lease_owner, j.log_tail) == ("queued", 0, None, "stopped")
    assert jobs.claim(store, "b", 30.0).attempts == 1


def test_cancel(store):
    queued, running = _submit(store, 2)
    assert jobs.claim(store, "a", 30.0).id == queued
    with store.begin() as s:
        jobs.cancel(s, running)  # the second, still queued: cancelled at once
    with store.begin() as s:
        assert jobs.get(s, running).state == "cancelled"
        assert jobs.cancel(s, queued).state == "running"  # the runner stops it at its next heartbeat
    assert jobs.heartbeat(store, queued, "a", 30.0) is True
    assert jobs.finish(store, queued, "a", "cancelled", error="cancelled on request")
    with store() as s, pytest.raises(jobs.JobError, match="nothing to cancel") as e:
        jobs.cancel(s, queued)
    assert e.value.status == 409
    with store() as s, pytest.raises(jobs.JobError, match="no job") as e:
        jobs.get(s, "nope")
    assert e.value.status == 404
