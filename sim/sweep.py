"""Bifurcation sweeps and 2-D regime maps over the paper's knobs, resumable, one branch or point per core.

A sweep runs a forward and a backward *continued* branch (each point starts from the previous point's end
state, so the pair shows hysteresis and coexisting attractors), or, with ``fresh``, independent points from
the steady state. Every finished point is written at once (JSON + NPZ, atomically) under ``DIR/points``; a
rerun of the same command skips finished points and continues each branch from its last saved state.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from sim.labels import LabelledRun, LabelOptions, label_run, section_points
from sim.params import OperatingPoint, ParameterError
from sim.presets import resolve
from sim.records import atomic_write
from sim.simulate import summary
from sim.spectrum import line_level_db, spectrum_db

#: The paper's five knobs: CLI name -> (OperatingPoint field, unit, the paper's range).
KNOBS: dict[str, tuple[str, str, tuple[float, float]]] = {
    "current": ("current_a", "A", (0.0, 50.0)),
    "voltage": ("voltage_v", "V", (200.0, 500.0)),
    "temperature-rise": ("temperature_rise_c", "°C", (0.0, 100.0)),
    "wear": ("wear_um", "µm", (0.0, 100.0)),
    "damping-ratio": ("damping_ratio", "", (0.02, 0.18)),
}


def baseline(knob: str) -> OperatingPoint:
    """docs/model.md decision 4: load from 10 A at 380 V; other knobs from the sweep's row of docs/model.md §7."""
    check_knob(knob)
    return OperatingPoint(wear_um=15.0) if knob == "damping-ratio" else OperatingPoint()


def check_knob(knob: str) -> str:
    if knob not in KNOBS:
        raise ParameterError(f"unknown parameter {knob!r}; choose one of {', '.join(KNOBS)}")
    return KNOBS[knob][0]


def with_knob(op: OperatingPoint, knob: str, value: float) -> OperatingPoint:
    field = check_knob(knob)
    if field == "current_a":
        return replace(op, current_a=value, stator_current_a=None, load_torque_nm=None)
    return replace(op, **{field: value})


@dataclass(frozen=True)
class PointTask:
    """One point to evaluate: where it lives on disk and what it is."""

    key: str
    preset: str | dict
    op: OperatingPoint
    coords: dict
    options: LabelOptions
    seed: int


def evaluate(task: PointTask, y0: np.ndarray | None, out: Path) -> np.ndarray | None:
    """Label one point, write its record and section values; return the end state (for continuation)."""
    record = {"key": task.key, **task.coords, "operating_point": asdict(task.op)}
    t0 = time.perf_counter()
    try:
        lr = label_run(resolve(task.preset), task.op, options=task.options, seed=task.seed, y0=y0)
    except (FloatingPointError, ValueError) as exc:  # no label for this point; the sweep goes on
        record.update(regime="failed", reason=str(exc), wall_s=time.perf_counter() - t0)
        _write_json(out / f"{task.key}.json", record)
        return None
    r = lr.result
    s = summary(r)
    record.update(**label_record(lr), current_lines_db=current_lines(r, s["mesh_frequency_hz"]),
                  wall_s=time.perf_counter() - t0)
    pts = section_points(r)
    _atomic_npz(out / f"{task.key}.npz", section=pts[:, lr.observed_planet], end_state=r.states[-1])
    _write_json(out / f"{task.key}.json", record)
    return r.states[-1]


def label_record(lr: LabelledRun) -> dict:
    """A labelled run's label, its evidence and the run's summary figures, JSON-friendly (sweeps and datasets)."""
    r = lr.result
    d = lr.to_dict()
    s = summary(r)
    lle = d["lle"] or {}
    return dict(
        regime=d["regime"], period=d["period"], lle=lle.get("value"), lle_converged=lle.get("converged"),
        k_01=d["k_01"], correlation_dimension=d["correlation_dimension"], impact_state=d["impact_state"],
        block_verdict=d["block_verdict"], observed_planet=d["observed_planet"], reasons=d["reasons"],
        load_share=s["load_share"], stator_rms_a=s["stator_rms_a"], slip_mean=s["slip_mean"],
        torque_e_mean_nm=s["torque_e_mean_nm"], speed_motor_mean_rpm=s["speed_motor_mean_rpm"],
        mesh_frequency_hz=s["mesh_frequency_hz"], events=sorted({e["kind"] for e in r.events}),
        extensions=d["extensions"], timings_s=d["timings_s"],
    )


def current_lines(result, f_mesh_hz: float) -> dict[str, float]:
    """What reaches the ammeter: i_a line levels at f_s ± f_m/2 and f_s ± f_m, and the broadband floor, all in
    dB re the fundamental (Hann, the whole record; the floor is the median level over 20–400 Hz)."""
    f, db = spectrum_db(result.i_abc_a[:, 0], result.fs_hz)
    f_s = result.model.preset.motor.supply_frequency_hz
    lines = {}
    for name, offset in (("fs-fm/2", -0.5), ("fs+fm/2", 0.5), ("fs-fm", -1.0), ("fs+fm", 1.0)):
        lines[name] = line_level_db(f, db, abs(f_s + offset * f_mesh_hz))[0]
    band = (f >= 20) & (f <= 400)
    lines["floor_20_400"] = float(np.median(db[band]))
    return lines


def _write_json(path: Path, obj: dict) -> None:
    atomic_write(path, lambda f: json.dump(obj, f, default=float), binary=False)


def _atomic_npz(path: Path, **arrays) -> None:
    atomic_write(path, lambda f: np.savez(f, **arrays), binary=True)


def done(out: Path, key: str) -> bool:
    return (out / f"{key}.json").exists()


def run_branch(tasks: list[PointTask], out: Path) -> int:
    """Evaluate tasks in order with continuation; resume from the last finished point's end state."""
    y = None
    n_new = 0
    for task in tasks:
        if done(out, task.key):
            state = out / f"{task.key}.npz"
            y = np.load(state)["end_state"] if state.exists() else None
            continue
        y = evaluate(task, y, out)
        n_new += 1
    return n_new


def _run_fresh(task: PointTask, out: Path) -> int:
    if done(out, task.key):
        return 0
    evaluate(task, None, out)
    return 1


@dataclass(frozen=True)
class SweepSpec:
    """A sweep as given on the command line; stored as ``sweep.json`` so a resume can check it is the same."""

    kind: str  # "bifurcation" or "regime-map"
    preset: str | dict  # a preset's name, or a candidate preset as Preset.to_dict()
    axes: tuple  # ((knob, values), ...)
    baseline: dict
    options: dict
    fresh: bool
    seed: int

    def tasks(self) -> dict[str, list[PointTask]]:
        """Branch name -> ordered tasks (a fresh run or a map: one branch whose points are independent)."""
        op0 = OperatingPoint(**self.baseline)
        opts = LabelOptions(**self.options)
        if self.kind == "bifurcation":
            (knob, values), = self.axes
            values = list(values)

            def branch(name: str, order: list[int]) -> list[PointTask]:
                return [PointTask(f"{name}-{i:04d}", self.preset, with_knob(op0, knob, values[i]),
                                  {"direction": name, "index": i, knob: values[i]}, opts, self.seed) for i in order]

            if self.fresh:
                return {"fresh": branch("fresh", list(range(len(values))))}
            return {"forward": branch("forward", list(range(len(values)))),
                    "backward": branch("backward", list(range(len(values)))[::-1])}
        (kx, xs), (ky, ys) = self.axes
        grid = []
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                op = with_knob(with_knob(op0, kx, x), ky, y)
                grid.append(PointTask(f"map-{j:03d}-{i:03d}", self.preset, op,
                                      {"ix": i, "iy": j, kx: x, ky: y}, opts, self.seed))
        return {"map": grid}


def run(spec: SweepSpec, out: Path, *, workers: int = 2,
        progress: Callable[[int, int], None] | None = None) -> list[dict]:
    """Run (or resume) a sweep into ``out``; returns all point records."""
    points = out / "points"
    points.mkdir(parents=True, exist_ok=True)
    spec_file = out / "sweep.json"
    spec_dict = json.loads(json.dumps(asdict(spec)))
    if spec_file.exists():
        stored = json.loads(spec_file.read_text())
        if stored != spec_dict:
            raise ParameterError(f"{out} holds a different sweep (see {spec_file}); choose another --out")
    else:
        _write_json(spec_file, spec_dict)
    branches = spec.tasks()
    total = sum(len(t) for t in branches.values())

    def count() -> int:
        return sum(1 for t in branches.values() for task in t if done(points, task.key))

    ctx = get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        if spec.fresh or spec.kind == "regime-map":
            futures = [pool.submit(_run_fresh, task, points) for t in branches.values() for task in t]
        else:
            futures = [pool.submit(run_branch, t, points) for t in branches.values()]
        pending = set(futures)
        while pending:
            finished = {f for f in pending if f.done()}
            for f in finished:
                f.result()  # a worker's exception surfaces here
            pending -= finished
            if progress is not None:
                progress(count(), total)
            if pending:
                time.sleep(0.5)
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown()
    return load_records(out)


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Interrupted (Ctrl-C, SIGTERM via the CLI) or a worker failed: stop the workers now rather than leave them
    computing as orphans; finished points are on disk and a rerun resumes from them."""
    for proc in list(getattr(pool, "_processes", {}).values()):
        proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def load_sections(out: Path, records: list[dict]) -> dict[str, np.ndarray]:
    """Each point's section values (δ_sp/b_c of its observed planet), by point key."""
    sections = {}
    for r in records:
        f = out / "points" / f"{r['key']}.npz"
        if f.exists():
            with np.load(f) as z:
                sections[r["key"]] = z["section"]
    return sections


def load_records(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "points").glob("*.json"))]


CSV_FIELDS = ("key", "direction", "index", "ix", "iy", "regime", "period", "lle", "lle_converged", "k_01",
              "correlation_dimension", "impact_state", "observed_planet", "stator_rms_a", "slip_mean",
              "torque_e_mean_nm", "wall_s", "load_share_1", "load_share_2", "load_share_3", "load_share_4", "events",
              "extensions")


def write_csv(records: list[dict], path: Path, knobs: list[str]) -> None:
    fields = [*CSV_FIELDS[:5], *knobs, *CSV_FIELDS[5:]]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in records:
            row = dict(r)
            for i, s in enumerate(r.get("load_share", [])[:4]):
                row[f"load_share_{i + 1}"] = s
            row["events"] = ";".join(r.get("events", []))
            w.writerow(row)
