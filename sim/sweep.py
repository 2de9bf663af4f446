"""Bifurcation sweeps and 2-D regime maps over the paper's knobs, resumable, one branch or point per core.

A sweep runs a forward and a backward *continued* branch (each point starts from the previous point's end
state, so the pair shows hysteresis and coexisting attractors), or, with ``fresh``, independent points from
the steady state. Every finished point is written at once (JSON + NPZ, atomically, by :mod:`sim.jobs`) under
``DIR/points``; a rerun of the same command skips finished points and continues each branch from its last saved
state.
"""

from __future__ import annotations

import csv
import itertools
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from sim import jobs
from sim.labels import LabelledRun, LabelOptions, column_name, label_run, section_points
from sim.params import KNOBS, OperatingPoint, ParameterError
from sim.presets import resolve
from sim.simulate import summary
from sim.spectrum import line_level_db, spectrum_db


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


def compute_point(task: PointTask, y0: np.ndarray | None) -> tuple[dict, dict[str, np.ndarray]]:
    """Label one point (from ``y0``, the previous point's end state, on a continued branch): its record and its
    arrays, the section values of its observed planet, every planet's section point (:func:`section_points`,
    so the labels can be read again under another rule without simulating) and its end state (what the branch
    carries on)."""
    record = {"key": task.key, **task.coords, "operating_point": asdict(task.op)}
    t0 = time.perf_counter()
    try:
        lr = label_run(resolve(task.preset), task.op, options=task.options, seed=task.seed, y0=y0)
    except (FloatingPointError, ValueError) as exc:  # no label for this point; the sweep goes on
        record.update(regime="failed", reason=str(exc), wall_s=time.perf_counter() - t0)
        return record, {}
    r = lr.result
    s = summary(r)
    record.update(**label_record(lr), current_lines_db=current_lines(r, s["mesh_frequency_hz"]),
                  wall_s=time.perf_counter() - t0)
    pts = section_points(r)
    return record, {"section": pts[:, lr.observed_planet], "section_points": pts, "end_state": r.states[-1]}


def label_record(lr: LabelledRun) -> dict:
    """A labelled run's label, its evidence and the run's summary figures, JSON-friendly (sweeps and datasets)."""
    r = lr.result
    d = lr.to_dict()
    s = summary(r)
    lle = d["lle"] or {}
    return dict(
        regime=d["regime"], period=d["period"], lle=lle.get("value"), lle_converged=lle.get("converged"),
        k_01=d["k_01"], correlation_dimension=d["correlation_dimension"], impact_state=d["impact_state"],
        block_verdict=d["block_verdict"], observed_planet=d["observed_planet"],
        k_01_observable=column_name(d["k_01_observable"], r.model.system.n_planets), reasons=d["reasons"],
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


@dataclass(frozen=True)
class SweepSpec:
    """A sweep as given on the command line; stored as ``sweep.json`` so a resume can check it is the same."""

    kind: str  # "bifurcation", "regime-map" (two axes) or "atlas" (any number: monitor.atlas)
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
        return {"map": [PointTask(f"map-{'-'.join(f'{i:03d}' for i in idx[::-1])}", self.preset, *self._grid_point(
            op0, idx), opts, self.seed) for idx in _grid_indices([len(v) for _, v in self.axes])]}

    def _grid_point(self, op0: OperatingPoint, idx: tuple[int, ...]) -> tuple[OperatingPoint, dict]:
        """A map's (or an atlas's) point at grid index ``idx``: its operating point and its coordinates (a 2-D
        map's indices as ``ix``, ``iy``; more axes' as ``index``, in the order of the axes)."""
        op, coords = op0, {}
        for (knob, values), i in zip(self.axes, idx, strict=True):
            op = with_knob(op, knob, values[i])
            coords[knob] = values[i]
        index = {"ix": idx[0], "iy": idx[1]} if len(idx) == 2 else {"index": list(idx)}
        return op, {**index, **coords}


def _grid_indices(shape: list[int]) -> list[tuple[int, ...]]:
    """Every index of a grid, the first axis varying fastest (a 2-D map row by row along x)."""
    return [idx[::-1] for idx in itertools.product(*(range(n) for n in shape[::-1]))]


def run(spec: SweepSpec, out: Path, *, workers: int = 2, scheduler: str | None = None,
        progress: Callable[[int, int], None] | None = None) -> list[dict]:
    """Run (or resume) a sweep into ``out``; returns all point records. A continued sweep's branches are chains
    (each point starts from its predecessor's end state); a fresh sweep's or a map's points are independent.
    ``scheduler``: a Dask scheduler's address (tcp://HOST:PORT) to compute the points on instead of ``workers``
    local processes."""
    points = out / "points"
    jobs.check_workers(workers)
    points.mkdir(parents=True, exist_ok=True)
    jobs.claim(out / "sweep.json", asdict(spec), what="sweep")
    branches = spec.tasks()
    continued = spec.kind == "bifurcation" and not spec.fresh
    chains = list(branches.values()) if continued else [[task] for t in branches.values() for task in t]
    total = sum(len(c) for c in chains)
    finished = sum(jobs.done(points, task.key) for c in chains for task in c)
    if progress is not None:
        progress(finished, total)
    for _ in jobs.run(compute_point, chains, points, workers=workers, scheduler=scheduler, carry="end_state"):
        finished += 1
        if progress is not None:
            progress(finished, total)
    return load_records(out)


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
