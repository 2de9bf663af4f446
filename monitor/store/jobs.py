"""Jobs in the store: submitted by the service, claimed, run and reported by a runner (:mod:`monitor.runner`).

Exactly one runner holds a job. :func:`claim` takes it with one conditional UPDATE — ``WHERE id = :id AND
(state = 'queued' OR state = 'running' AND lease_expires_at < now)`` — so of two runners racing for a job one
updates a row and the other none, on SQLite (writers serialised) as on PostgreSQL (the second UPDATE re-checks
the row after the first commits). The holder renews its lease with each :func:`heartbeat`; a runner that died
stops renewing, its lease runs out and another runner reclaims the job (``attempts`` counts the claims; past
:data:`MAX_ATTEMPTS` the job fails with the reason rather than run again).
"""

from __future__ import annotations

import os
import socket
import uuid
from dataclasses import dataclass
from datetime import timedelta

import sqlalchemy as sa
from sqlalchemy.orm import Session, sessionmaker

from monitor.store.db import utc_now
from monitor.store.tables import JobRow

#: claims of one job before it is failed instead of run again (a job that kills its runner must not loop)
MAX_ATTEMPTS = 3
LOG_TAIL_CHARS = 4000
FINAL_STATES = ("succeeded", "failed", "cancelled")


class JobError(ValueError):
    """A job request refused: ``status`` 404 (unknown) or 409 (its state forbids it)."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def runner_id() -> str:
    """This process's lease owner name: host, pid and a random tag (a reused pid is another owner)."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"


def submit(s: Session, kind: str, spec: dict) -> JobRow:
    job = JobRow(id=str(uuid.uuid4()), kind=kind, spec=spec, state="queued", created_at=utc_now())
    s.add(job)
    s.flush()
    return job


def get(s: Session, job_id: str) -> JobRow:
    job = s.get(JobRow, job_id)
    if job is None:
        raise JobError(404, f"no job {job_id!r}")
    return job


def list_jobs(s: Session, state: str | None = None, limit: int = 100) -> list[JobRow]:
    q = sa.select(JobRow).order_by(JobRow.created_at.desc()).limit(limit)
    return list(s.scalars(q if state is None else q.where(JobRow.state == state)))


def _claimable(now):
    return sa.or_(JobRow.state == "queued", sa.and_(JobRow.state == "running", JobRow.lease_expires_at < now))


@dataclass(frozen=True)
class Claim:
    """A job this runner holds: its id, kind, spec and the how-manieth claim this is."""

    id: str
    kind: str
    spec: dict
    attempts: int


def claim(sessions: sessionmaker[Session], owner: str, lease_s: float) -> Claim | None:
    """The oldest claimable job, now held by ``owner`` for ``lease_s``; None when there is none. A job whose
    claims reached :data:`MAX_ATTEMPTS` is failed here with the reason and the next one tried."""
    while True:
        now = utc_now()
        with sessions.begin() as s:
            candidates = list(s.scalars(sa.select(JobRow.id).where(_claimable(now), JobRow.cancel_requested.is_(False))
                                        .order_by(JobRow.created_at).limit(8)))
        if not candidates:
            return None
        for job_id in candidates:
            with sessions.begin() as s:
                taken = s.execute(
                    sa.update(JobRow).where(JobRow.id == job_id, _claimable(now))
                    .values(state="running", lease_owner=owner, lease_expires_at=now + timedelta(seconds=lease_s),
                            heartbeat_at=now, attempts=JobRow.attempts + 1,
                            started_at=sa.func.coalesce(JobRow.started_at, now))
                    .execution_options(synchronize_session=False)).rowcount
            if taken != 1:
                continue  # another runner was first
            with sessions.begin() as s:
                job = s.get(JobRow, job_id)
                if job.attempts > MAX_ATTEMPTS:
                    _end(job, "failed", error=f"interrupted {job.attempts - 1} times (its runner stopped before it "
                                              f"finished each time): not run again")
                    continue
                return Claim(job.id, job.kind, dict(job.spec), job.attempts)


def heartbeat(sessions: sessionmaker[Session], job_id: str, owner: str, lease_s: float, *,
              progress: float | None = None, log_tail: str | None = None) -> bool | None:
    """Renew the lease and report progress (0–1) and the log's tail. Returns whether a cancel was asked, or
    None when ``owner`` no longer holds the job (its lease ran out and another runner took it): stop then."""
    now = utc_now()
    values: dict = {"heartbeat_at": now, "lease_expires_at": now + timedelta(seconds=lease_s)}
    if progress is not None:
        values["progress"] = min(max(float(progress), 0.0), 1.0)
    if log_tail is not None:
        values["log_tail"] = log_tail[-LOG_TAIL_CHARS:]
    with sessions.begin() as s:
        held = s.execute(sa.update(JobRow).where(JobRow.id == job_id, JobRow.lease_owner == owner,
                                                 JobRow.state == "running").values(**values)
                         .execution_options(synchronize_session=False)).rowcount
        if held != 1:
            return None
        return bool(s.scalar(sa.select(JobRow.cancel_requested).where(JobRow.id == job_id)))


def _end(job: JobRow, state: str, *, result: dict | None = None, error: str | None = None) -> None:
    job.state, job.finished_at, job.lease_owner, job.lease_expires_at = state, utc_now(), None, None
    if state == "succeeded":
        job.progress = 1.0
    job.result, job.error = result, error


def finish(sessions: sessionmaker[Session], job_id: str, owner: str, state: str, *, result: dict | None = None,
           error: str | None = None, log_tail: str | None = None) -> bool:
    """End a held job (succeeded, failed or cancelled); False when ``owner`` had lost it (nothing written)."""
    assert state in FINAL_STATES, state
    with sessions.begin() as s:
        job = s.get(JobRow, job_id, with_for_update=True)
        if job is None or job.lease_owner != owner or job.state != "running":
            return False
        _end(job, state, result=result, error=error)
        if log_tail is not None:
            job.log_tail = log_tail[-LOG_TAIL_CHARS:]
        return True


def requeue(sessions: sessionmaker[Session], job_id: str, owner: str, *, log_tail: str | None = None) -> bool:
    """Give a held job back to the queue (its runner is stopping): the next claim resumes it, and this claim does
    not count against :data:`MAX_ATTEMPTS`."""
    values: dict = {"state": "queued", "lease_owner": None, "lease_expires_at": None,
                    "attempts": JobRow.attempts - 1}
    if log_tail is not None:
        values["log_tail"] = log_tail[-LOG_TAIL_CHARS:]
    with sessions.begin() as s:
        return s.execute(sa.update(JobRow).where(JobRow.id == job_id, JobRow.lease_owner == owner,
                                                 JobRow.state == "running").values(**values)
                         .execution_options(synchronize_session=False)).rowcount == 1


def cancel(s: Session, job_id: str) -> JobRow:
    """Cancel a job: a queued one at once, a running one by its runner at its next heartbeat; a finished one is
    refused (409)."""
    job = get(s, job_id)
    if job.state in FINAL_STATES:
        raise JobError(409, f"job {job_id} has {job.state}: nothing to cancel")
    job.cancel_requested = True
    if job.state == "queued":
        _end(job, "cancelled", error="cancelled before it started")
    return job


def release_dead(sessions: sessionmaker[Session]) -> int:
    """Expire the leases of running jobs whose owner was a process of this host that no longer exists (a killed
    server), so they are reclaimed now rather than when the lease runs out; how many."""
    host = socket.gethostname()
    with sessions.begin() as s:
        rows = list(s.execute(sa.select(JobRow.id, JobRow.lease_owner).where(JobRow.state == "running")))
        dead = [job_id for job_id, owner in rows if _dead_here(owner, host)]
        if dead:
            s.execute(sa.update(JobRow).where(JobRow.id.in_(dead), JobRow.state == "running")
                      .values(lease_expires_at=utc_now() - timedelta(seconds=1))
                      .execution_options(synchronize_session=False))
    return len(dead)


def _dead_here(owner: str | None, host: str) -> bool:
    parts = (owner or "").split(":")
    if len(parts) != 3 or parts[0] != host or not parts[1].isdigit():
        return False
    try:
        os.kill(int(parts[1]), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def counts(s: Session) -> dict[str, int]:
    """Jobs per state."""
    return dict(s.execute(sa.select(JobRow.state, sa.func.count()).group_by(JobRow.state)).all())
