"""A labelled set of windows straight from the labeller and the sensor model (no dataset files): a handful of
operating points, each labelled by sim.labels.label_run on a short record, cut into windows."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from monitor.classifier import split_targets, target
from monitor.training import OPERATING_FIELDS, LabelledWindows
from monitor.window import Window
from sim.asset import Asset
from sim.labels import LabelOptions, label_run
from sim.params import OperatingPoint
from sim.presets import get_preset
from sim.sensor import SensorModel

#: Short records: 700 section points (≈ 1.2 s at 20 kHz, enough for a 1 s window), no exponent.
FAST_LABELS = LabelOptions(section_points=700, lyapunov_returns=0, transient_s=0.3, transient_mesh_periods=300)


def damping_sweep(values: Sequence[float], wear_um: float = 15.0) -> list[OperatingPoint]:
    """The damping sweep at 15 µm wear that crosses chaos, quasi-periodic, period-2 and period-1."""
    return [OperatingPoint(damping_ratio=float(z), wear_um=wear_um) for z in values]


def labelled_windows(points: Sequence[OperatingPoint], *, windows_per_point: int = 2,
                     options: LabelOptions = FAST_LABELS, seed: int = 0,
                     sensor: SensorModel | None = None) -> LabelledWindows:
    """``windows_per_point`` clean 1 s, 10 kHz windows of each labelled point (uncertain points left out)."""
    sensor = SensorModel() if sensor is None else sensor
    asset = Asset.from_preset(get_preset("paper"))
    rng = np.random.default_rng(seed)
    windows, targets, ids, ops = [], [], [], []
    for k, op in enumerate(points):
        run = label_run("paper", op, options=options, seed=seed)
        if run.regime.regime not in ("periodic", "quasi_periodic", "chaotic"):
            continue
        r = run.result
        for sw in sensor.windows(r.i_abc_a, r.v_ll_v, r.fs_hz, rng, count=windows_per_point):
            windows.append(Window(sw.current_a, sw.voltage_v, sw.fs_hz, asset))
            targets.append(target(run.regime.regime, run.regime.period))
            ids.append(f"p{k}")
            ops.append(asdict(op))
    operating = {f: np.array([np.nan if o[f] is None else o[f] for o in ops], dtype=float) for f in OPERATING_FIELDS}
    return LabelledWindows(windows, np.array(targets, dtype=object), np.array(ids, dtype=object),
                           np.full(len(windows), np.nan), operating)


def write_dataset(path: Path, data: LabelledWindows) -> Path:
    """``data`` in the dataset format (dataset.json, manifest.parquet, signals.zarr), as sim.dataset writes it."""
    import pandas as pd
    import zarr

    regimes, periods = split_targets(data.targets)
    rows = []
    for i, (r, n, p, w) in enumerate(zip(regimes, periods, data.points, data.windows, strict=True)):
        rows.append({"window_id": f"{p}-{i}", "point_id": str(p), "array_index": i, "regime": r,
                     "period": int(n) if n else None, "lle": np.nan, "k_01": np.nan, "impact_state": None,
                     "trainable": True, **{f: v[i] for f, v in data.operating.items()}, "snr_db": data.snr_db[i],
                     "seed": 0, "fs_hz": w.fs_hz, "window_s": w.duration_s})
    path.mkdir(parents=True, exist_ok=True)
    manifest = pd.DataFrame(rows)
    manifest["period"] = manifest["period"].astype("Int64")
    manifest.to_parquet(path / "manifest.parquet")
    group = zarr.open_group(path / "signals.zarr", mode="w")
    group.create_array("current_a", data=np.stack([w.current_a for w in data.windows]).astype(np.float32))
    group.create_array("voltage_v", data=np.stack([w.voltage_v for w in data.windows]).astype(np.float32))
    (path / "dataset.json").write_text(json.dumps({"config": {"generator": "tests/monitor/labelled.py"},
                                                   "asset": asdict(data.windows[0].asset)}))
    return path
