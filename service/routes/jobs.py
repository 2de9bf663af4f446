"""Retraining jobs over HTTP: ``GET /v1/datasets``; ``POST /v1/jobs`` (admin: 202, the job's id and Location),
``GET /v1/jobs[/{id}]`` (state, progress, log tail, result), ``DELETE /v1/jobs/{id}`` (admin: cancel). The
service only queues and reads: a runner process (:mod:`monitor.jobrunner`) does the work."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

import sqlalchemy as sa
from fastapi import APIRouter, Path, Query
from fastapi.responses import Response
from pydantic import BaseModel, Field

from monitor.jobrunner import JobSpec, JobSpecError, check
from monitor.store import jobs
from monitor.store.tables import JOB_STATES, DatasetRow, JobRow
from service.deps import AdminDep, StoreDep
from service.errors import ClientError, json_response
from service.schemas import NativeError

router = APIRouter(prefix="/v1", tags=["jobs"])

JobId = Annotated[str, Path(description="the job's id (a UUID)", max_length=36)]
_ERRORS = {404: {"model": NativeError, "description": "no such job"}}
_ADMIN = {401: {"model": NativeError, "description": "no X-API-Key header"},
          403: {"model": NativeError, "description": "wrong key, or no EPG_API_KEY configured"}}


class Dataset(BaseModel):
    id: str = Field(description="the hash of its options: the same spec is the same dataset")
    spec: dict = Field(description="the epg dataset options it was made with")
    points: int | None
    job_id: str | None
    created_at: datetime


class Job(BaseModel):
    id: str
    kind: str = Field(description="dataset, train or retrain (both)")
    state: Literal[JOB_STATES]  # type: ignore[valid-type]
    spec: dict
    progress: float = Field(description="0 to 1")
    log_tail: str = Field(description="the end of its commands' output")
    result: dict | None = Field(description="dataset_id, model_id, scores, activated, activation")
    error: str | None
    cancel_requested: bool
    attempts: int = Field(description="claims by a runner (a restart resumes it with another)")
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None


class JobList(BaseModel):
    jobs: list[Job]


def _job(j: JobRow) -> dict:
    return {k: getattr(j, k) for k in Job.model_fields}


@router.get("/datasets", response_model=list[Dataset], summary="The datasets made on this server")
def list_datasets(store: StoreDep) -> list[dict]:
    with store() as s:
        return [{"id": d.id, "spec": d.spec, "points": d.points, "job_id": d.job_id, "created_at": d.created_at}
                for d in s.scalars(sa.select(DatasetRow).order_by(DatasetRow.created_at))]


_JOB_LINKS = {name: {"operationId": op, "parameters": {"job_id": "$response.body#/id"}}
              for name, op in (("GetJob", "getJob"), ("CancelJob", "cancelJob"))}


@router.post("/jobs", status_code=202, response_model=Job, dependencies=[AdminDep], operation_id="submitJob",
             responses={**_ADMIN, 202: {"links": _JOB_LINKS},
                        422: {"model": NativeError, "description": "a spec its commands would refuse"}},
             summary="Queue a job: a dataset and/or a training, its scoring and activation")
def submit(spec: JobSpec, store: StoreDep) -> Response:
    with store.begin() as s:
        try:
            check(spec, s)
        except JobSpecError as exc:
            raise ClientError(422, ("body", *exc.loc), str(exc)) from None
        job = jobs.submit(s, spec.kind, spec.model_dump(exclude_none=True))
        body = Job(**_job(job)).model_dump(mode="json")
    response = json_response(body, 202)
    response.headers["Location"] = f"/v1/jobs/{job.id}"
    return response


@router.get("/jobs", response_model=JobList, summary="Jobs, newest first")
def list_jobs(store: StoreDep, state: Annotated[Literal[JOB_STATES] | None,  # type: ignore[valid-type]
                                                Query(description="only jobs in this state")] = None,
              limit: Annotated[int, Query(ge=1, le=1000)] = 100) -> dict:
    with store() as s:
        return {"jobs": [_job(j) for j in jobs.list_jobs(s, state, limit)]}


@router.get("/jobs/{job_id}", response_model=Job, responses=_ERRORS, operation_id="getJob",
            summary="A job: state, progress, log, result")
def get_job(job_id: JobId, store: StoreDep) -> dict:
    with store() as s:
        try:
            return _job(jobs.get(s, job_id))
        except jobs.JobError as exc:
            raise ClientError(exc.status, ("path", "job_id"), str(exc), "not_found") from None


@router.delete("/jobs/{job_id}", response_model=Job, dependencies=[AdminDep], operation_id="cancelJob",
               responses={**_ADMIN, **_ERRORS, 409: {"model": NativeError, "description": "it has finished"}},
               summary="Cancel a job (a running one stops at its runner's next heartbeat)")
def cancel(job_id: JobId, store: StoreDep) -> dict:
    try:
        with store.begin() as s:
            return _job(jobs.cancel(s, job_id))
    except jobs.JobError as exc:
        raise ClientError(exc.status, ("path", "job_id"), str(exc), {404: "not_found"}.get(exc.status, "conflict")
                          ) from None
