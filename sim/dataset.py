"""Labelled datasets for training regime classifiers: sampled operating points, sensor windows, a resumable store.

``epg dataset`` samples operating points over the paper's knobs (Latin hypercube or grid), labels each with
:func:`sim.labels.label_run` and cuts its record into sensor windows (:class:`sim.sensor.SensorModel`) at each
SNR. Layout of ``DIR`` (a contract: columns and arrays may be added, none renamed or removed):

- ``dataset.json``: the generation config, the preset (name, version, sha256), the :class:`sim.asset.Asset`
  fields, the environment (git revision, library versions) and, once complete, the class counts;
- ``points/<point_id>.json`` (+ ``.npz``, float32 windows): one file pair per finished point, each written
  atomically by :mod:`sim.jobs` (temp file + rename, the ``.npz`` first, so a ``.json`` means the point is done).
  A rerun of the same command skips them: an interrupted run continues where it stopped;
- ``manifest.parquet``: one row per window (a failed point: one row without signals, ``array_index`` <NA>);
- ``signals.zarr``: arrays ``current_a`` and ``voltage_v``, float32 (n_windows, n_samples, 3), one chunk per
  window. Both are consolidated from ``points/`` once every point is done; the manifest is written last, so
  its presence means the dataset is complete.

Everything random in a point comes from its own seed stream (the job seed and the point's hash), so the data do
not depend on the number of workers or on the order in which points finish.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import shutil
import tempfile
import time
from collections import Counter
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import pandas as pd

from sim import jobs
from sim.asset import Asset
from sim.labels import LABEL_SOLVER, LabelOptions, label_run
from sim.params import OperatingPoint, ParameterError
from sim.presets import get_preset
from sim.records import atomic_write, environment
from sim.sensor import SensorModel, edge_samples
from sim.simulate import SimulationResult, simulate_model
from sim.sweep import KNOBS, label_record

FORMAT = "epg-dataset/1"
DESCRIPTION, MANIFEST, SIGNALS, POINTS = "dataset.json", "manifest.parquet", "signals.zarr", "points"
ARRAYS = {"current_a": "A", "voltage_v": "V"}
TRAINABLE = ("periodic", "quasi_periodic", "chaotic")
SAMPLERS = ("lhs", "grid")
#: Knob ranges by OperatingPoint field: the paper's (sim.sweep.KNOBS).
PAPER_RANGES: dict[str, tuple[float, float]] = {f: r for f, _, r in KNOBS.values()}
LIBRARIES = ("pandas", "pyarrow", "zarr", "dask", "distributed")


@dataclass(frozen=True)
class DatasetConfig:
    """What a dataset is made of; stored in ``dataset.json`` so that a resume can check it is the same job.

    ``ranges``: OperatingPoint field -> (low, high) for the sampled knobs (low == high fixes a knob; the other
    fields keep the paper's baseline); ``snr_db``: one window set per entry, None = clean; ``sensor``: the
    measurement chain without its SNR (set per entry of ``snr_db``); ``seed`` seeds the sampler, the simulator's
    planet perturbation and, with each point's hash, the point's sensor draws.
    """

    points: int = 100
    sampler: str = "lhs"
    ranges: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(PAPER_RANGES))
    snr_db: tuple[float | None, ...] = (None, 70.0, 50.0, 30.0)
    windows_per_point: int = 2
    seed: int = 0
    preset: str = "paper"
    sensor: SensorModel = SensorModel()
    options: LabelOptions = LabelOptions()
    min_class_points: int = 0
    refine_rounds: int = 4
    refine_points: int = 24
    refine_radius: float = 0.03

    def __post_init__(self) -> None:
        if self.sampler not in SAMPLERS:
            raise ParameterError(f"sampler {self.sampler!r}: choose one of {', '.join(SAMPLERS)}")
        if not 1 <= self.points <= 1_000_000 or not 1 <= self.windows_per_point <= 1000:
            raise ParameterError(f"points = {self.points} must be in [1, 1e6] and windows per point = "
                                 f"{self.windows_per_point} in [1, 1000]")
        if not (0 <= self.min_class_points <= 1_000_000 and 0 <= self.refine_rounds <= 100
                and 1 <= self.refine_points <= 100_000 and 0.0 < self.refine_radius <= 0.5):
            raise ParameterError(f"refinement: min_class_points = {self.min_class_points} must be in [0, 1e6], "
                                 f"refine_rounds = {self.refine_rounds} in [0, 100], refine_points = "
                                 f"{self.refine_points} in [1, 1e5], refine_radius = {self.refine_radius} in (0, 0.5]")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed = {self.seed!r} must be a non-negative integer")
        if not self.snr_db or len(set(self.snr_db)) != len(self.snr_db):
            raise ParameterError(f"snr_db = {self.snr_db!r}: give one or more distinct SNRs (None = clean)")
        if self.sensor.current_snr_db is not None or self.sensor.voltage_snr_db is not None:
            raise ParameterError("DatasetConfig.sensor must leave the SNRs unset: they come from snr_db")
        for snr in self.snr_db:
            _sensor(self.sensor, snr)  # validates the SNR's range
        for name, (lo, hi) in self.ranges.items():
            if name not in PAPER_RANGES:
                raise ParameterError(f"unknown range {name!r}; choose among {', '.join(PAPER_RANGES)}")
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ParameterError(f"range of {name}: need finite low <= high, got {lo}:{hi}")
            for value in (lo, hi):
                OperatingPoint(**{name: value})  # a value the model refuses fails here, naming the field
        try:
            edge_samples(LABEL_SOLVER.sample_rate_hz, self.sensor.fs_hz)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None

    def to_dict(self) -> dict:
        """JSON form (what ``dataset.json`` stores as ``config``)."""
        return {"points": self.points, "sampler": self.sampler,
                "ranges": {k: [float(lo), float(hi)] for k, (lo, hi) in self.ranges.items()},
                "snr_db": list(self.snr_db), "windows_per_point": self.windows_per_point, "seed": self.seed,
                "preset": self.preset, "sensor": asdict(self.sensor), "label_options": asdict(self.options),
                "refinement": {"min_class_points": self.min_class_points, "rounds": self.refine_rounds,
                               "points": self.refine_points, "radius": self.refine_radius},
                "simulation_rate_hz": LABEL_SOLVER.sample_rate_hz}


@dataclass(frozen=True)
class PointTask:
    """One operating point to label and cut into windows: everything a worker needs, and nothing else."""

    index: int
    point_id: str
    preset: str
    op: OperatingPoint
    options: LabelOptions
    sim_seed: int
    sensors: tuple[SensorModel, ...]  # one per window, in window order
    snr_db: tuple[float | None, ...]  # per window
    window_seeds: tuple[int, ...]  # per window
    design_round: int = 0  # 0: the base design; k: refinement round k

    @property
    def key(self) -> str:
        """The point's file name under ``points/`` (:mod:`sim.jobs`)."""
        return self.point_id


def _sensor(base: SensorModel, snr_db: float | None) -> SensorModel:
    return replace(base, current_snr_db=snr_db, voltage_snr_db=snr_db)


def sample_points(config: DatasetConfig) -> list[OperatingPoint]:
    """The operating points of the design, in a fixed order: a seeded Latin hypercube, or a full grid."""
    from scipy.stats import qmc

    d = len(_free_knobs(config))
    if config.sampler == "lhs":
        unit = qmc.LatinHypercube(d, rng=np.random.default_rng(config.seed)).random(config.points) if d else \
            np.zeros((config.points, 0))
    else:
        k = round(config.points ** (1 / d)) if d else 1
        if k**d != config.points:
            raise ParameterError(f"a grid over {d} knobs needs k^{d} points (e.g. {max(k, 2) ** d}), got "
                                 f"{config.points}; fix a knob with low == high, or use the lhs sampler")
        unit = np.array(list(itertools.product(np.linspace(0.0, 1.0, k), repeat=d))).reshape(-1, d)
    return _points(config, unit)


def _free_knobs(config: DatasetConfig) -> list[tuple[str, float, float]]:
    return [(name, lo, hi) for name, (lo, hi) in config.ranges.items() if hi > lo]


def _points(config: DatasetConfig, unit: np.ndarray) -> list[OperatingPoint]:
    """Operating points from coordinates in the unit cube of the free knobs (the others fixed at their value)."""
    free = _free_knobs(config)
    fixed = {name: lo for name, (lo, hi) in config.ranges.items() if hi == lo}
    return [OperatingPoint(**fixed, **{name: round(float(lo + u * (hi - lo)), 6)
                                       for (name, lo, hi), u in zip(free, row, strict=True)}) for row in unit]


def refinement(config: DatasetConfig, records: list[dict], design_round: int) -> list[OperatingPoint]:
    """Round ``design_round``'s new points: ``refine_points`` around the points of each trainable class that has
    at least one but fewer than ``min_class_points`` points in ``records`` (seeds taken in turn, in point order;
    Gaussian steps of ``refine_radius`` in the unit cube, reflected at its faces). None when no class is short."""
    free = _free_knobs(config)
    counts = Counter(r["regime"] for r in records)
    short = [c for c in TRAINABLE if 0 < counts[c] < config.min_class_points]
    if not short or not free:
        return []
    rng = np.random.default_rng([config.seed, design_round])
    unit = []
    for regime in short:
        seeds = sorted((r for r in records if r["regime"] == regime), key=lambda r: r["point_index"])
        centres = np.array([[(r["operating_point"][name] - lo) / (hi - lo) for name, lo, hi in free] for r in seeds])
        steps = rng.normal(0.0, config.refine_radius, (config.refine_points, len(free)))
        u = centres[np.arange(config.refine_points) % len(seeds)] + steps
        unit.append(1.0 - np.abs(1.0 - np.abs(u) % 2.0))  # reflect into [0, 1]
    return _points(config, np.concatenate(unit))


def point_id(preset_sha256: str, op: OperatingPoint, options: LabelOptions, sim_seed: int) -> str:
    """Hash of everything that decides a point's label: the preset's parameters, the knobs, the labeller's
    settings and the simulator's seed."""
    payload = json.dumps({"preset_sha256": preset_sha256, "operating_point": asdict(op),
                          "label_options": asdict(options), "sim_seed": sim_seed}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def plan(config: DatasetConfig, points: list[OperatingPoint] | None = None, *, start: int = 0,
         design_round: int = 0) -> list[PointTask]:
    """The job's points (the base design unless ``points`` are given, numbered from ``start``), each with its id
    and its windows' sensors and seeds."""
    sha = get_preset(config.preset).sha256
    sensors = tuple(_sensor(config.sensor, snr) for snr in config.snr_db for _ in range(config.windows_per_point))
    snrs = tuple(snr for snr in config.snr_db for _ in range(config.windows_per_point))
    tasks = []
    for i, op in enumerate(sample_points(config) if points is None else points, start):
        pid = point_id(sha, op, config.options, config.seed)
        stream = np.random.SeedSequence([config.seed, int(pid, 16)])
        seeds = tuple(int(c.generate_state(1, np.uint64)[0] >> np.uint64(1)) for c in stream.spawn(len(sensors)))
        tasks.append(PointTask(i, pid, config.preset, op, config.options, config.seed, sensors, snrs, seeds,
                               design_round))
    if len({t.point_id for t in tasks}) < len(tasks):
        raise ParameterError("some sampled points coincide (too few free knobs for the number of points?)")
    return tasks


def compute_point(task: PointTask) -> tuple[dict, dict[str, np.ndarray]]:
    """Label one point and cut its windows: (the point's record, its float32 arrays). Runs on a worker; a point
    without a label (the run failed, stalled or fell short) comes back as ``regime = "failed"``, no arrays."""
    t0 = time.perf_counter()
    record = {"point_id": task.point_id, "point_index": task.index, "design_round": task.design_round,
              "operating_point": asdict(task.op),
              "sim_seed": task.sim_seed, "code_version": environment()["git_revision"], "windows": []}
    try:
        lr = label_run(task.preset, task.op, options=task.options, seed=task.sim_seed)
        record.update(label_record(lr))
        r = lr.result
        i_abc, v_ll, extended_s = long_enough_record(r, task.sensors[0])
        record["record_extended_s"] = extended_s
        cur, vol = task.sensors[0].decimate(i_abc, v_ll, r.fs_hz)  # the sensors share the window rate
        windows = []
        for j, (sensor, snr, seed) in enumerate(zip(task.sensors, task.snr_db, task.window_seeds, strict=True)):
            draws = sensor.draw(np.random.default_rng(seed), cur.shape[0], r.fs_hz)
            windows.append(sensor.replay(cur, vol, sensor.fs_hz, draws))
            record["windows"].append({"window_id": f"{task.point_id}-{j:03d}", "snr_db": snr, "seed": seed,
                                      "sensor_draws": draws, "fs_hz": sensor.fs_hz, "window_s": sensor.window_s})
    except (FloatingPointError, ValueError) as exc:  # no label for this point; the dataset goes on
        record.update(regime="failed", reasons=[str(exc)], windows=[])
        windows = []
    record["wall_s"] = time.perf_counter() - t0
    arrays = {"current_a": np.array([w.current_a for w in windows], dtype=np.float32),
              "voltage_v": np.array([w.voltage_v for w in windows], dtype=np.float32)} if windows else {}
    return record, arrays


#: Seconds of record beyond a long window's length and filter edges, over which a point's windows start (they
#: would otherwise all be nearly the same stretch).
START_SPREAD_S = 1.0


def long_enough_record(result: SimulationResult, sensor: SensorModel) -> tuple[np.ndarray, np.ndarray, float]:
    """The labelled run's currents and line voltages (n, 3), continued past their end when a window of
    ``sensor.window_s`` plus the decimation filter's edges needs more (to that plus :data:`START_SPREAD_S`), and
    the seconds added (0.0 when none were).

    The label belongs to the operating point (its section points, exponent and 0–1 test read the labelled
    record), so a longer window only simulates on: from the labelled run's last state, on its clock (no supply
    phase jump), with the labeller's solver. A continuation that fails raises FloatingPointError (no windows)."""
    edge = edge_samples(result.fs_hz, sensor.fs_hz)
    need_s = sensor.window_s + 2 * (edge + 1) / sensor.fs_hz
    have_s = result.i_abc_a.shape[0] / result.fs_hz
    if have_s >= need_s:
        return result.i_abc_a, result.v_ll_v, 0.0
    more_s = need_s - have_s + START_SPREAD_S
    ext = simulate_model(result.model, duration_s=more_s, transient_s=0.0, options=LABEL_SOLVER,
                         y0=result.states[-1], t0_s=float(result.t_s[-1]))
    if not ext.ok:
        raise FloatingPointError(f"continuing the labelled record by {more_s:.3g} s ended early "
                                 f"({ext.stats['status']}); no windows")
    # The continuation's first sample is the labelled record's last state again.
    return (np.concatenate([result.i_abc_a, ext.i_abc_a[1:]]), np.concatenate([result.v_ll_v, ext.v_ll_v[1:]]),
            more_s)


@dataclass(frozen=True)
class Report:
    """What a run did: points in the job, computed in this run, windows, wall time, points per regime."""

    points: int
    computed: int
    windows: int
    wall_s: float
    regimes: dict[str, int]


def generate(config: DatasetConfig, out: Path, *, workers: int = 2, scheduler: str | None = None,
             quiet: bool = False) -> Report:
    """Run (or resume) a dataset job into ``out`` — the base design, then the refinement rounds, each planned
    from the records so far — and consolidate the manifest and the signals."""
    jobs.check_workers(workers)
    out = Path(out)
    points = out / POINTS
    points.mkdir(parents=True, exist_ok=True)
    jobs.claim(out / DESCRIPTION, _description(config, None), what="dataset", compare=("config", "preset"), indent=2)
    jobs.remove_temporaries(out, (DESCRIPTION, MANIFEST, SIGNALS))
    t0 = time.perf_counter()
    tasks, records, batch, computed = [], [], plan(config), 0
    for design_round in range(1, config.refine_rounds + 2):
        computed += _run(batch, points, workers, scheduler, quiet)
        tasks += batch
        records += [json.loads((points / f"{t.point_id}.json").read_text()) for t in batch]
        known = {t.point_id for t in tasks}
        batch = [t for t in plan(config, refinement(config, records, design_round), start=len(tasks),
                                 design_round=design_round) if t.point_id not in known] \
            if design_round <= config.refine_rounds else []
        if not batch:
            break
    regimes = dict(sorted(Counter(r["regime"] for r in records).items()))
    if not (out / MANIFEST).exists():
        _consolidate(out, config, records)
    return Report(len(tasks), computed, sum(len(r["windows"]) for r in records), time.perf_counter() - t0, regimes)


def _run(tasks: list[PointTask], points: Path, workers: int, scheduler: str | None, quiet: bool) -> int:
    """Compute and store the tasks not yet on disk; how many were computed."""
    from tqdm import tqdm

    todo = sum(not jobs.done(points, t.key) for t in tasks)
    with tqdm(total=len(tasks), initial=len(tasks) - todo, unit="pt", disable=True if quiet else None) as bar:
        for _ in jobs.run_points(compute_point, tasks, points, workers=workers, scheduler=scheduler):
            bar.update(1)
    return todo


def _description(config: DatasetConfig, counts: dict | None) -> dict:
    preset = get_preset(config.preset)
    asset = Asset.from_preset(preset)
    return {"format": FORMAT, "config": config.to_dict(),
            "preset": {"name": preset.name, "version": preset.version, "sha256": preset.sha256},
            "asset": asset.to_dict(),
            "environment": environment(LIBRARIES), "counts": counts}


def _consolidate(out: Path, config: DatasetConfig, records: list[dict]) -> None:
    """Signals into ``signals.zarr`` (built beside it, then renamed), then the manifest, then the counts."""
    import zarr

    starts = np.cumsum([0] + [len(r["windows"]) for r in records])
    rows = [row for r, start in zip(records, starts[:-1], strict=True) for row in _rows(r, config, int(start))]
    shape = (int(starts[-1]), config.sensor.window_samples, 3)
    tmp = Path(tempfile.mkdtemp(dir=out, prefix=f".{SIGNALS}."))
    try:
        root = zarr.open_group(tmp, mode="w", attributes={"fs_hz": config.sensor.fs_hz, "format": FORMAT})
        arrays = {name: root.create_array(name, shape=shape, chunks=(1, *shape[1:]), dtype="float32",
                                          dimension_names=("window", "sample", "phase"),
                                          attributes={"units": unit})
                  for name, unit in ARRAYS.items()}
        for r, start in zip(records, starts[:-1], strict=True):
            if r["windows"]:
                with np.load(out / POINTS / f"{r['point_id']}.npz") as z:
                    for name, arr in arrays.items():
                        arr[start:start + len(r["windows"])] = z[name]
        target = out / SIGNALS
        if target.exists():  # left by a run killed before its manifest: never read without one
            shutil.rmtree(target)
        os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    manifest = _frame(rows)
    atomic_write(out / MANIFEST, lambda f: manifest.to_parquet(f, index=False), binary=True)
    counts = {"points": dict(Counter(r["regime"] for r in records)),
              "windows": {k: int(v) for k, v in manifest["regime"][manifest["array_index"].notna()]
                          .value_counts().items()},
              "trainable_windows": int(manifest["trainable"].sum())}
    description = _description(config, counts)
    atomic_write(out / DESCRIPTION, lambda f: json.dump(description, f, indent=2), binary=False)


def _rows(r: dict, config: DatasetConfig, start: int) -> list[dict]:
    """A point's manifest rows: one per window (its signals at ``start`` + j), or a single one without signals
    for a failed point."""
    preset = get_preset(config.preset)
    share = r.get("load_share")
    base = {
        "point_id": r["point_id"], "point_index": r["point_index"], "design_round": r.get("design_round", 0),
        "regime": r["regime"],
        "period": r.get("period"), "lle": r.get("lle"), "lle_converged": r.get("lle_converged"),
        "k_01": r.get("k_01"), "correlation_dimension": r.get("correlation_dimension"),
        "impact_state": r.get("impact_state"), "block_verdict": r.get("block_verdict"),
        "observed_planet": r.get("observed_planet"), "extensions": r.get("extensions"),
        "reasons": "; ".join(r.get("reasons") or []), "trainable": r["regime"] in TRAINABLE,
        **r["operating_point"], "sim_seed": r["sim_seed"], "preset": preset.name, "preset_sha256": preset.sha256,
        "code_version": r["code_version"], "stator_rms_a": r.get("stator_rms_a"), "slip_mean": r.get("slip_mean"),
        "load_share_min": min(share) if share else None, "torque_e_mean_nm": r.get("torque_e_mean_nm"),
        "speed_motor_mean_rpm": r.get("speed_motor_mean_rpm"), "mesh_frequency_hz": r.get("mesh_frequency_hz"),
        "events": ";".join(r.get("events", [])),
    }
    if not r["windows"]:
        return [{**base, "window_id": f"{r['point_id']}-failed", "array_index": None, "snr_db": None, "seed": None,
                 "sensor_draws": None, "start_s": None, "fs_hz": config.sensor.fs_hz,
                 "window_s": config.sensor.window_s}]
    return [{**base, "window_id": w["window_id"], "array_index": start + j, "snr_db": w["snr_db"], "seed": w["seed"],
             "sensor_draws": json.dumps(w["sensor_draws"]), "start_s": w["sensor_draws"]["start_s"],
             "fs_hz": w["fs_hz"], "window_s": w["window_s"]} for j, w in enumerate(r["windows"])]


def _dtype_of(default: object) -> str:
    """Column dtype of an OperatingPoint field, from its default: model names, switches, numbers (None: NaN)."""
    return "str" if isinstance(default, str) else "bool" if isinstance(default, bool) else "float64"


#: Manifest columns in order, with their pandas dtypes (nullable where a failed point has no value).
COLUMNS: dict[str, str] = {
    "window_id": "str", "point_id": "str", "point_index": "int64", "design_round": "int64", "array_index": "Int64",
    "regime": "str",
    "period": "Int64", "lle": "float64", "lle_converged": "boolean", "k_01": "float64",
    "correlation_dimension": "float64", "impact_state": "str", "block_verdict": "str", "observed_planet": "Int64",
    "extensions": "Int64", "reasons": "str", "trainable": "bool",
    **{f.name: _dtype_of(f.default) for f in fields(OperatingPoint)},
    "snr_db": "float64", "seed": "Int64", "sim_seed": "int64", "sensor_draws": "str", "start_s": "float64",
    "fs_hz": "float64", "window_s": "float64", "preset": "str", "preset_sha256": "str", "code_version": "str",
    "stator_rms_a": "float64", "slip_mean": "float64", "load_share_min": "float64", "torque_e_mean_nm": "float64",
    "speed_motor_mean_rpm": "float64", "mesh_frequency_hz": "float64", "events": "str",
}


def _frame(rows: list[dict]) -> pd.DataFrame:
    return pd.DataFrame({name: pd.array([row[name] for row in rows], dtype=dtype) for name, dtype in COLUMNS.items()})


@dataclass(frozen=True, eq=False)
class Dataset:
    """A finished dataset: ``manifest`` (one row per window), ``asset``, ``config`` (``dataset.json``), and the
    signals as zarr arrays ``current_a``/``voltage_v`` (read lazily; row ``array_index`` of the manifest)."""

    path: Path
    description: dict
    manifest: pd.DataFrame
    asset: Asset
    current_a: object  # zarr.Array
    voltage_v: object  # zarr.Array

    @property
    def config(self) -> dict:
        return self.description["config"]

    @property
    def trainable(self) -> np.ndarray:
        """Rows labelled periodic, quasi-periodic or chaotic (uncertain and failed points are left out)."""
        return self.manifest["trainable"].to_numpy(dtype=bool)

    def signals(self, i: int, n_samples: int | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        """Manifest row ``i`` (by position): current (n, 3) A, line voltages (n, 3) V, sample rate Hz; only the
        first ``n_samples`` read if given (a shorter record of the same window)."""
        row = self.manifest.iloc[i]
        if pd.isna(row["array_index"]):
            raise ValueError(f"manifest row {i} ({row['window_id']}) has no signals: the point failed "
                             f"({row['reasons']})")
        k, n = int(row["array_index"]), self.current_a.shape[1] if n_samples is None else n_samples
        return self.current_a[k, :n], self.voltage_v[k, :n], float(row["fs_hz"])

    def operating_point(self, i: int) -> OperatingPoint:
        """The operating point of manifest row ``i`` (to rerun or inspect it)."""
        row = self.manifest.iloc[i]
        cast = {"str": str, "bool": bool, "float64": lambda v: None if pd.isna(v) else float(v)}
        return OperatingPoint(**{f.name: cast[_dtype_of(f.default)](row[f.name]) for f in fields(OperatingPoint)})


def open_dataset(path: Path | str) -> Dataset:
    """Open a dataset written by :func:`generate`; refuses an incomplete one (rerun its command to finish it)."""
    import zarr

    path = Path(path)
    missing = [name for name in (DESCRIPTION, MANIFEST, SIGNALS) if not (path / name).exists()]
    if missing:
        raise FileNotFoundError(f"{path} is not a complete epg dataset (missing {', '.join(missing)}); rerun the "
                                "epg dataset command that made it to finish it")
    description = json.loads((path / DESCRIPTION).read_text())
    manifest = pd.read_parquet(path / MANIFEST)
    root = zarr.open_group(path / SIGNALS, mode="r")
    current, voltage = root["current_a"], root["voltage_v"]
    if current.shape[0] != manifest["array_index"].notna().sum() or voltage.shape != current.shape:
        raise ValueError(f"{path}: {SIGNALS} holds {current.shape[0]} windows, the manifest "
                         f"{manifest['array_index'].notna().sum()}")
    return Dataset(path, description, manifest, Asset.from_dict(description["asset"]), current, voltage)


def parse_ranges(text: str | None) -> dict[str, tuple[float, float]]:
    """``current=0:50,voltage=300:420,wear=10`` (knob or field names; one value fixes a knob) over the paper's."""
    ranges = dict(PAPER_RANGES)
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, span = item.partition("=")
        name = name.strip()
        field_name = KNOBS[name][0] if name in KNOBS else name
        if not sep or field_name not in PAPER_RANGES:
            raise ParameterError(f"--ranges: {item!r} is not KNOB=LOW:HIGH with KNOB one of {', '.join(KNOBS)}")
        try:
            values = [float(v) for v in span.split(":")]
        except ValueError:
            raise ParameterError(f"--ranges: {item!r}: LOW:HIGH must be numbers") from None
        if len(values) not in (1, 2):
            raise ParameterError(f"--ranges: {item!r} is not KNOB=LOW:HIGH or KNOB=VALUE")
        ranges[field_name] = (values[0], values[-1])
    return ranges


def parse_snrs(text: str) -> tuple[float | None, ...]:
    """``clean,70,50,30`` -> (None, 70.0, 50.0, 30.0)."""
    try:
        return tuple(None if v.strip() == "clean" else float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ParameterError(f"--snr-db takes comma-separated dB values or 'clean', got {text!r}") from None

