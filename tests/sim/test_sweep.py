"""Sweeps: branches, resume after an interruption, a changed sweep refused, the CLI's outputs."""

import json
from dataclasses import asdict

import numpy as np
import pytest

from epg.cli import main
from sim import sweep
from sim.labels import LabelOptions, column_name, label_run, section_points
from sim.params import ParameterError

TINY = asdict(LabelOptions(section_points=100, lyapunov_returns=0, transient_mesh_periods=50, transient_s=0.1,
                           max_extensions=0))


def _spec(values=(20.0, 30.0), fresh=False):
    return sweep.SweepSpec(kind="bifurcation", preset="paper", axes=(("current", tuple(values)),),
                           baseline=asdict(sweep.baseline("current")), options=TINY, fresh=fresh, seed=0)


def test_branches_run_in_order_and_resume(tmp_path):
    spec = _spec()
    tasks = spec.tasks()
    assert [t.coords["current"] for t in tasks["forward"]] == [20.0, 30.0]
    assert [t.coords["current"] for t in tasks["backward"]] == [30.0, 20.0]
    records = {r["key"]: r for r in sweep.run(spec, tmp_path, workers=2)}
    assert sorted(records) == ["backward-0000", "backward-0001", "forward-0000", "forward-0001"]
    # 20 and 30 A at 10 µm wear are chaotic from either side (K ≈ 0.996, broadband; measured).
    assert {r["regime"] for r in records.values()} == {"chaotic"}
    assert {r["impact_state"] for r in records.values()} == {"double_sided"}
    points = tmp_path / "points"
    # The second forward point is the label of a run from the first one's end state, not from the steady state.
    with np.load(points / "forward-0000.npz") as z:
        continued = label_run("paper", tasks["forward"][1].op, options=LabelOptions(**TINY), seed=0, y0=z["end_state"])
    with np.load(points / "forward-0001.npz") as z:  # every planet's section point, to relabel without simulating
        assert np.array_equal(z["section_points"], section_points(continued.result))
        assert np.array_equal(z["section"], z["section_points"][:, continued.observed_planet])
    assert records["forward-0001"]["k_01"] == continued.regime.k_01
    assert records["forward-0001"]["k_01_observable"] == column_name(continued.regime.k_01_observable, 4)
    assert records["forward-0001"]["k_01"] != records["backward-0000"]["k_01"]  # 30 A from the steady state
    kept = (points / "forward-0000.json").stat().st_mtime_ns
    (points / "forward-0001.json").unlink()  # as if interrupted before the last point
    (points / "forward-0001.npz").unlink()
    again = {r["key"]: r for r in sweep.run(spec, tmp_path, workers=1)}
    assert again.keys() == records.keys() and (points / "forward-0001.json").exists()
    assert (points / "forward-0000.json").stat().st_mtime_ns == kept
    # Resumed from the end state stored on disk: the same point as from the one passed on in memory.
    assert {k: v for k, v in again["forward-0001"].items() if k not in ("wall_s", "timings_s")} == \
        {k: v for k, v in records["forward-0001"].items() if k not in ("wall_s", "timings_s")}
    assert not list(points.glob(".*"))  # no temporary files left behind


def test_a_different_sweep_in_the_same_folder_is_refused(tmp_path):
    sweep.run(_spec(values=(20.0,), fresh=True), tmp_path, workers=1)
    with pytest.raises(ParameterError, match="holds a different sweep"):
        sweep.run(_spec(values=(25.0,), fresh=True), tmp_path, workers=1)


def test_baselines_follow_decision_4():
    assert sweep.baseline("damping-ratio").wear_um == 15.0
    assert sweep.baseline("current").wear_um == 10.0 and sweep.baseline("voltage").current_a == 10.0
    op = sweep.with_knob(sweep.baseline("voltage"), "current", 25.0)
    assert op.current_a == 25.0
    with pytest.raises(ParameterError, match="unknown parameter"):
        sweep.baseline("speed")


@pytest.mark.slow
def test_bifurcate_cli_writes_csv_and_diagram(tmp_path, capsys):
    args = ["bifurcate", "--param", "wear", "--from", "10", "--to", "40", "--points", "2", "--section-points", "100",
            "--lyapunov-returns", "0", "--out", str(tmp_path), "--quiet", "--workers", "2"]
    assert main(args) == 0
    assert (tmp_path / "bifurcation.png").stat().st_size > 10_000
    rows = (tmp_path / "sweep.csv").read_text().splitlines()
    assert rows[0].startswith("key,direction,index") and len(rows) == 5
    assert "wrote" in capsys.readouterr().out
    spec = json.loads((tmp_path / "sweep.json").read_text())
    assert spec["axes"] == [["wear", [10.0, 40.0]]]
    assert main(["regime-map", "--x", "wear", "--y", "wear", "--out", str(tmp_path / "m")]) == 2


def _without_timings(records: list[dict]) -> dict[str, dict]:
    return {r["key"]: {k: v for k, v in r.items() if k not in ("wall_s", "timings_s")} for r in records}


@pytest.mark.slow
def test_bifurcate_and_regime_map_on_a_dask_cluster_give_the_local_points(tmp_path, capsys):
    from dask.distributed import LocalCluster

    tiny = ["--section-points", "100", "--lyapunov-returns", "0", "--quiet"]
    bifurcate = ["bifurcate", "--param", "current", "--from", "20", "--to", "30", "--points", "2", *tiny]
    regime_map = ["regime-map", "--x", "current", "--x-from", "20", "--x-to", "30", "--nx", "2", "--y", "wear",
                  "--y-from", "10", "--y-to", "10", "--ny", "1", *tiny]
    for args in (bifurcate, regime_map):
        assert main([*args, "--workers", "1", "--out", str(tmp_path / f"{args[0]}-local")]) == 0
    with LocalCluster(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as cluster:
        for args in (bifurcate, regime_map):
            assert main([*args, "--scheduler", cluster.scheduler_address,
                         "--out", str(tmp_path / f"{args[0]}-dask")]) == 0
    for name, count in (("bifurcate", 4), ("regime-map", 2)):
        local = _without_timings(sweep.load_records(tmp_path / f"{name}-local"))
        assert len(local) == count
        assert _without_timings(sweep.load_records(tmp_path / f"{name}-dask")) == local
    capsys.readouterr()
    refused = ["bifurcate", "--param", "wear", "--points", "1", *tiny, "--scheduler", "tcp://127.0.0.1:9",
               "--out", str(tmp_path / "refused")]
    assert main(refused) == 2
    assert "cannot connect to the Dask scheduler" in capsys.readouterr().err


def _children(pid: int) -> set[int]:
    import os

    out = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.add(int(entry))
            except (OSError, ValueError, IndexError):
                pass
    return out


@pytest.mark.slow
def test_sigterm_stops_the_workers_and_keeps_finished_points(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "epg", "bifurcate", "--param", "wear", "--from", "10", "--to", "40", "--points",
           "6", "--section-points", "100", "--lyapunov-returns", "0", "--out", str(tmp_path), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 240
    while not list((tmp_path / "points").glob("*.json")) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "rerun the same command to resume" in err
    time.sleep(1.0)
    alive = {w for w in workers if os.path.exists(f"/proc/{w}") and open(f"/proc/{w}/stat").read().split()[2] != "Z"}
    assert not alive
    assert list((tmp_path / "points").glob("*.json"))  # finished points kept
    assert not list((tmp_path / "points").glob(".*"))  # no half-written files
