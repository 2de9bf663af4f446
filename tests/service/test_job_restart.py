"""A retraining job survives its server being killed: ``epg serve`` is SIGKILLed while the job's dataset is
being generated; its runner and the runner's ``epg dataset`` die with it (PR_SET_PDEATHSIG), the job goes back
to the queue (never left "running"), and a new server on the same store resumes it — the dataset from the points
already on disk — trains, scores, activates the model as asked, and rolls back."""

from __future__ import annotations

import re
import time
from pathlib import Path

import httpx
import pytest
import sqlalchemy as sa
from live_server import Server

from monitor.store import db
from monitor.store.tables import JobRow

pytestmark = [pytest.mark.slow, pytest.mark.system]
KEY = {"X-API-Key": "restart"}
#: a small dataset over the damping that crosses chaos and period 2 at 15 µm wear (both classes in each fold)
DATASET = {"points": 6, "window": 0.5, "section_points": 380, "lyapunov_returns": 0, "snr_db": "clean,50",
           "windows_per_point": 2, "workers": 1,
           "ranges": "damping-ratio=0.02:0.16,wear=15,current=10,voltage=380,temperature-rise=50"}
TIMEOUT_S = 1800.0


def _wait(client: httpx.Client, job_id: str, done, timeout_s: float = TIMEOUT_S) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if done(job):
            return job
        time.sleep(1.0)
    raise AssertionError(f"job {job_id} not done within {timeout_s} s: {job}")


def _state_in_store(data: Path, job_id: str, timeout_s: float = 60.0) -> str:
    """The job's state as the store holds it, once its dying runner has let go (within ``timeout_s``)."""
    engine = db.engine_for(db.default_url(data))
    deadline = time.monotonic() + timeout_s
    try:
        while True:
            with engine.connect() as connection:
                state = connection.scalar(sa.select(JobRow.state).where(JobRow.id == job_id))
            if state != "running" or time.monotonic() > deadline:
                return state
            time.sleep(0.5)
    finally:
        engine.dispose()


def test_a_killed_server_s_job_is_resumed_by_the_next(tmp_path: Path):
    data = tmp_path / "data"
    env = {"EPG_API_KEY": KEY["X-API-Key"], "EPG_DATA_DIR": str(data), "EPG_JOB_BEAT_S": "1"}
    first = Server(workers=1, timeout_s=600, env=env)
    t0 = time.monotonic()
    with httpx.Client(base_url=first.url, timeout=60.0) as c:
        default = c.get("/v1/models").json()["active"]
        r = c.post("/v1/jobs", json={"dataset": DATASET, "train": {"folds": 2}, "score": {"bootstrap": 20},
                                     "activate": "always"}, headers=KEY)
        assert r.status_code == 202, r.text
        job_id = r.json()["id"]
        job = _wait(c, job_id, lambda j: j["progress"] > 0 or j["state"] != "running" and j["state"] != "queued")
        assert job["state"] == "running", job
    first.proc.kill()  # SIGKILL: no shutdown of its own
    first.proc.wait()
    killed_at = time.monotonic()
    assert _state_in_store(data, job_id) == "queued"  # its runner, told by the kernel, gave it back
    points = data / "datasets"
    [folder] = list(points.iterdir())
    done_before = len(list((folder / "points").glob("*.json")))
    second = Server(workers=1, timeout_s=600, env=env)
    try:
        with httpx.Client(base_url=second.url, timeout=60.0) as c:
            job = _wait(c, job_id, lambda j: j["state"] in ("succeeded", "failed", "cancelled"))
            finished_at = time.monotonic()
            log = job["log_tail"]
            assert job["state"] == "succeeded", (job["error"], log)
            assert log.count("claimed by") == 2 and "queued again" in log, log
            computed = [int(n) for n in re.findall(r"(\d+) points computed", log)]
            assert computed and computed[-1] == DATASET["points"] - done_before, (computed, done_before, log)
            result = job["result"]
            assert result["activated"] and result["trained_on"] == result["dataset_id"] == folder.name
            assert c.get("/v1/models").json()["active"] == result["model_id"] != default
            assert result["scores"]["new"]["50 dB"]["macro_f1"] >= 0
            assert [d["id"] for d in c.get("/v1/datasets").json()] == [folder.name]
            assert c.post("/v1/models/rollback", headers=KEY).json()["active"] == default
    finally:
        second.stop()
        first.stop()
    print(f"restart: killed after {killed_at - t0:.0f} s with {done_before}/{DATASET['points']} points on disk; "
          f"resumed and succeeded {finished_at - killed_at:.0f} s later ({computed[-1]} points computed after the "
          f"restart), model {result['model_id']} activated, rolled back to {default}")
