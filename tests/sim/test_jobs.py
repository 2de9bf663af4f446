"""The point-job engine on a cheap computation: chains carry their array on, a rerun skips finished points and
resumes each chain from disk, the backends agree, a failing point stops the job with the finished points kept,
and a folder holding another job is refused, naming its file."""

import json
from dataclasses import dataclass

import numpy as np
import pytest

from sim import jobs
from sim.params import ParameterError


@dataclass(frozen=True)
class Step:
    key: str
    value: float | None  # None: the point fails (a record, no arrays); negative: the computation raises


def running_sum(task: Step, start: np.ndarray | None) -> tuple[dict, dict[str, np.ndarray]]:
    """The chain's running sum: this point's value plus what the previous point carried on."""
    if task.value is None:
        return {"key": task.key, "failed": True}, {}
    if task.value < 0:
        raise ValueError(f"cannot compute {task.key}")
    total = task.value + (0.0 if start is None else float(start[0]))
    return {"key": task.key, "total": total, "started_from": None if start is None else float(start[0])}, \
        {"total": np.array([total])}


def alone(task: Step) -> tuple[dict, dict[str, np.ndarray]]:
    return running_sum(task, None)


CHAINS = [[Step("a0", 1.0), Step("a1", 2.0), Step("a2", 4.0)], [Step("b0", 10.0), Step("b1", None), Step("b2", 20.0)]]


def totals(folder) -> dict[str, float | None]:
    return {p.stem: json.loads(p.read_text()).get("total") for p in sorted(folder.glob("*.json"))}


def test_chains_carry_their_array_on_and_a_failed_point_passes_nothing(tmp_path):
    stored = [task.key for task, _ in jobs.run(running_sum, CHAINS, tmp_path, workers=1, carry="total")]
    assert sorted(stored) == ["a0", "a1", "a2", "b0", "b1", "b2"]
    assert totals(tmp_path) == {"a0": 1.0, "a1": 3.0, "a2": 7.0, "b0": 10.0, "b1": None, "b2": 20.0}
    assert not (tmp_path / "b1.npz").exists()
    with np.load(tmp_path / "a2.npz") as z:
        assert z.files == ["total"] and z["total"].tolist() == [7.0]


def test_independent_points_start_from_nothing(tmp_path):
    list(jobs.run_points(alone, [t for chain in CHAINS for t in chain], tmp_path, workers=1))
    assert totals(tmp_path) == {"a0": 1.0, "a1": 2.0, "a2": 4.0, "b0": 10.0, "b1": None, "b2": 20.0}


def test_a_rerun_skips_finished_points_and_resumes_each_chain_from_disk(tmp_path):
    list(jobs.run(running_sum, CHAINS, tmp_path, workers=1, carry="total"))
    kept = {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.json") if p.stem != "a1"}
    for suffix in (".json", ".npz"):
        (tmp_path / f"a1{suffix}").unlink()
    (tmp_path / ".a1.json.tmp123").write_text("half")  # a killed run's temp file
    again = [task.key for task, _ in jobs.run(running_sum, CHAINS, tmp_path, workers=1, carry="total")]
    assert again == ["a1"]
    assert json.loads((tmp_path / "a1.json").read_text())["started_from"] == 1.0  # a0's total, read from disk
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.json") if p.stem != "a1"} == kept
    assert not list(tmp_path.glob(".*"))
    assert list(jobs.run(running_sum, CHAINS, tmp_path, workers=1, carry="total")) == []


def test_a_failing_point_stops_the_job_and_keeps_the_finished_ones(tmp_path):
    chain = [Step("c0", 1.0), Step("c1", -1.0), Step("c2", 1.0)]
    with pytest.raises(ValueError, match="cannot compute c1"):
        list(jobs.run(running_sum, [chain], tmp_path, workers=1, carry="total"))
    assert totals(tmp_path) == {"c0": 1.0} and not list(tmp_path.glob(".*"))


@pytest.mark.slow
def test_a_pool_of_processes_gives_what_this_process_gives(tmp_path):
    for name in ("one", "two", "bad"):
        (tmp_path / name).mkdir()
    list(jobs.run(running_sum, CHAINS, tmp_path / "one", workers=1, carry="total"))
    stored = list(jobs.run(running_sum, CHAINS, tmp_path / "two", workers=2, carry="total"))
    assert len(stored) == 6 and totals(tmp_path / "two") == totals(tmp_path / "one")
    with pytest.raises(ValueError, match="cannot compute c1"):
        list(jobs.run(running_sum, [[Step("c0", 1.0), Step("c1", -1.0)]], tmp_path / "bad", workers=2,
                      carry="total"))
    assert totals(tmp_path / "bad") == {"c0": 1.0}


@pytest.mark.slow
def test_a_dask_scheduler_gives_what_this_process_gives(tmp_path):
    from dask.distributed import LocalCluster

    (tmp_path / "one").mkdir()
    (tmp_path / "dask").mkdir()
    list(jobs.run(running_sum, CHAINS, tmp_path / "one", workers=1, carry="total"))
    with LocalCluster(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as cluster:
        stored = list(jobs.run(running_sum, CHAINS, tmp_path / "dask", scheduler=cluster.scheduler_address,
                               carry="total"))
    assert len(stored) == 6 and totals(tmp_path / "dask") == totals(tmp_path / "one")


def test_a_folder_holding_another_job_is_refused_naming_its_file(tmp_path):
    path = tmp_path / "job.json"
    jobs.claim(path, {"config": {"points": (1, 2)}, "environment": "here"}, what="job", compare=("config",))
    assert json.loads(path.read_text()) == {"config": {"points": [1, 2]}, "environment": "here"}
    jobs.claim(path, {"config": {"points": [1, 2]}, "environment": "elsewhere"}, what="job", compare=("config",))
    with pytest.raises(ParameterError, match=f"{tmp_path} holds a different job \\(see {path}\\)"):
        jobs.claim(path, {"config": {"points": [1, 3]}, "environment": "here"}, what="job", compare=("config",))
    with pytest.raises(ParameterError, match="holds a different job"):
        jobs.claim(path, {"config": {"points": [1, 2]}, "environment": "elsewhere"}, what="job")


@pytest.mark.parametrize("workers", [0, 257])
def test_a_bad_number_of_workers_is_refused(tmp_path, workers):
    with pytest.raises(ParameterError, match=f"workers = {workers} must be in"):
        list(jobs.run(running_sum, CHAINS, tmp_path, workers=workers))
