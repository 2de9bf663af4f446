"""The operating-window atlas: the labeller's regime over the knobs a plant reads or estimates (the paper's current
I₂′, the line voltage, the gear temperature rise, the tooth wear), on a coarse grid, shipped beside the default model.

Built by ``epg atlas`` as a regime map of any number of axes (:class:`sim.sweep.SweepSpec` of kind ``atlas``:
independent points from the steady state, resumable, on local processes or a Dask scheduler); stored as one
Parquet table, a row per grid point, whose schema metadata carry the grid, the labeller's options and the preset's
content hash — so that a changed preset is one rerun of the command, and a stale atlas is known as such
(:meth:`Atlas.check_preset`).

Interpolation rule (what :meth:`Atlas.expected` answers between grid points): the regime is a class, so it is not
averaged. The point's *cell* is the 2^d grid points around it (an axis on which it sits on a node contributes that
node only). The expected regime is the label of the cell's nearest grid point *that the labeller decided*,
distances measured in grid spacings (Euclidean over the axes); ``uncertain`` — the labeller's "no decision" at that
grid point, not a regime of the gear — answers only where no point of the cell is decided. Points equally near
(a point halfway between two grid values) give the least stable of their classes (:data:`RISK`: chaotic before
quasi-periodic before periodic; a failed run before all): an advice never promises periodic on evidence split
evenly. When the cell's points do not all carry the answer's label the answer says so (``boundary``: a regime
boundary or an undecided grid point is in the cell, and the point may lie on either side). Outside the grid on any
axis there is no answer (``outside the model's range``), never an extrapolation.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from monitor.models import DEFAULT_ATLAS
from sim.labels import LabelOptions
from sim.params import KNOBS, OperatingPoint, ParameterError
from sim.presets import DEFAULT_PRESET, resolve

#: The knobs of the atlas, in the order of its axes (the paper's names, as in ``epg bifurcate --param``).
ATLAS_KNOBS = ("current", "voltage", "temperature-rise", "wear")

#: The shipped grid (``epg atlas``'s default): the current every 5 A over the paper's range, the voltage at the
#: paper's ends and the rated 380 V (at fixed load it moves only the slip), the temperature rise at 0, the baseline
#: 50 and 100 °C, the wear new, at the baseline 10 µm and at 40 µm (just past the 38 µm replace threshold). 297
#: points, ~3.5 s of CPU each on a quiet core (what the shipped one took under load: docs/advice.md).
DEFAULT_AXES: dict[str, tuple[float, ...]] = {
    "current": tuple(float(v) for v in range(0, 51, 5)),
    "voltage": (200.0, 380.0, 500.0),
    "temperature-rise": (0.0, 50.0, 100.0),
    "wear": (0.0, 10.0, 40.0),
}

#: The labeller's lengths for the atlas: the paper comparison's 2000 section points, a 500-return exponent.
DEFAULT_OPTIONS = LabelOptions(section_points=2000, lyapunov_returns=500)


#: The labeller's label where it did not decide: no regime, so it never stands for the grid points around it.
UNDECIDED = "uncertain"
#: Classes by how much they ask of an operator, least first: of grid points equally near, the last one here wins.
RISK = ("periodic", "quasi_periodic", "chaotic", "failed")

#: Relative distance (of an axis's span) within which a value is taken as the grid value it is next to.
SNAP = 1e-9

#: The schema metadata key holding the atlas's description (JSON).
META_KEY = b"epg.atlas"
FORMAT = 1

#: What the atlas stores per grid point, from the sweep's records.
_COLUMNS = {"regime": "string", "period": "int16", "lle": "float32", "stator_rms_a": "float32",
            "slip_mean": "float32", "speed_motor_mean_rpm": "float32", "wall_s": "float32"}


def regime_name(regime: str | None, period: int | None) -> str:
    """One label per grid point: ``periodic-n`` for a period-n orbit, else the labeller's regime."""
    if regime == "periodic" and period:
        return f"periodic-{int(period)}"
    return str(regime)


def regime_class(label: str) -> str:
    """The class of a label (``periodic-3`` → ``periodic``): what the classifier, findings and windows compare."""
    return "periodic" if label.startswith("periodic") else label


def check_axes(axes: dict[str, tuple[float, ...]]) -> dict[str, tuple[float, ...]]:
    """The atlas's axes in :data:`ATLAS_KNOBS` order, each strictly increasing with at least two values."""
    if set(axes) != set(ATLAS_KNOBS):
        raise ParameterError(f"an atlas has the axes {', '.join(ATLAS_KNOBS)}; got {', '.join(axes) or 'none'}")
    out = {}
    for knob in ATLAS_KNOBS:
        values = tuple(float(v) for v in axes[knob])
        if len(values) < 2 or any(b <= a for a, b in itertools.pairwise(values)):
            raise ParameterError(f"atlas axis {knob}: needs >= 2 strictly increasing values, got {values}")
        out[knob] = values
    return out


def parse_axes(text: str | None) -> dict[str, tuple[float, ...]]:
    """``--axes``: ``KNOB=V1:V2:...`` or ``KNOB=LO..HI/N`` (N evenly spaced values), comma separated; knobs not
    given keep :data:`DEFAULT_AXES`."""
    axes = dict(DEFAULT_AXES)
    for item in (text or "").split(","):
        if not item.strip():
            continue
        knob, _, spec = item.partition("=")
        knob = knob.strip()
        if knob not in ATLAS_KNOBS:
            raise ParameterError(f"--axes: unknown knob {knob!r}; choose among {', '.join(ATLAS_KNOBS)}")
        try:
            if ".." in spec:
                span, _, n = spec.partition("/")
                lo, hi = (float(v) for v in span.split(".."))
                axes[knob] = tuple(np.linspace(lo, hi, int(n)).round(12).tolist())
            else:
                axes[knob] = tuple(float(v) for v in spec.split(":"))
        except ValueError:
            raise ParameterError(f"--axes {item!r}: give KNOB=V1:V2:... or KNOB=LO..HI/N") from None
    return check_axes(axes)


def sweep_spec(preset: str, axes: dict[str, tuple[float, ...]], options: LabelOptions, seed: int = 0):
    """The atlas as a sweep: every grid point from the steady state, other knobs at the paper's baseline."""
    from sim.sweep import SweepSpec

    axes = check_axes(axes)
    return SweepSpec(kind="atlas", preset=preset, axes=tuple((k, axes[k]) for k in ATLAS_KNOBS),
                     baseline=asdict(OperatingPoint()), options=asdict(options), fresh=True, seed=seed)


def build(out: Path, *, preset: str = DEFAULT_PRESET, axes: dict[str, tuple[float, ...]] | None = None,
          options: LabelOptions = DEFAULT_OPTIONS, workers: int = 2, scheduler: str | None = None,
          work: Path | None = None, progress: Callable[[int, int], None] | None = None) -> Path:
    """Compute (or resume) the atlas's points under ``work`` (``OUT/work`` by default) and write
    ``OUT/atlas.parquet``; returns its path. Stored with it: the points this run computed and its wall time, and
    the sum of every point's own wall time (what the whole grid cost, over all the runs that made it)."""
    from sim import sweep

    spec = sweep_spec(preset, axes or DEFAULT_AXES, options)
    work = work or out / "work"
    t0 = time.perf_counter()
    before = len(list((work / "points").glob("*.json"))) if (work / "points").exists() else 0
    records = sweep.run(spec, work, workers=workers, scheduler=scheduler, progress=progress)
    p = resolve(preset)
    meta = {"preset": p.name, "preset_version": p.version, "preset_sha256": p.sha256,
            "axes": {k: list(v) for k, v in spec.axes}, "options": spec.options, "baseline": spec.baseline,
            "seed": spec.seed, "computed_this_run": len(records) - before,
            "points_wall_s": round(sum(r.get("wall_s") or 0.0 for r in records), 1),
            "wall_s_this_run": round(time.perf_counter() - t0, 1), "command": "epg atlas"}
    return write(out / "atlas.parquet", records, meta)


def write(path: Path, records: list[dict], meta: dict) -> Path:
    """The atlas file: a row per grid point (its knobs, label and the figures of :data:`_COLUMNS`; ``records``
    as the sweep writes them), ``meta`` (with the axes and the preset's hash) in the schema metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    records = sorted(records, key=lambda r: r["key"])
    table = {KNOBS[k][0]: pa.array([r[k] for r in records], pa.float64()) for k in ATLAS_KNOBS}
    for name, kind in _COLUMNS.items():
        values = [r.get(name) for r in records]
        if name == "regime":
            values = [regime_name(r.get("regime"), r.get("period")) for r in records]
        table[name] = pa.array(values, kind)
    meta = {"format": FORMAT, **meta, "points": len(records)}
    t = pa.table(table).replace_schema_metadata({META_KEY: json.dumps(meta).encode()})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(t, tmp, compression="zstd")
    tmp.replace(path)
    return path


@dataclass(frozen=True)
class Lookup:
    """What the atlas expects at one point (:meth:`Atlas.expected`).

    ``regime`` is the label (``periodic-n``, ``quasi_periodic``, ``chaotic``, ``uncertain``: the labeller could not
    decide there) or None outside the grid; ``boundary`` is True when the cell's grid points disagree; ``cell``
    lists the labels of the cell; ``outside`` names the knobs outside the grid, with the grid's range."""

    regime: str | None
    boundary: bool
    cell: tuple[str, ...]
    nearest: dict[str, float]
    outside: dict[str, tuple[float, float]]

    @property
    def in_range(self) -> bool:
        return not self.outside

    def to_dict(self) -> dict:
        return {"regime": self.regime, "regime_class": regime_class(self.regime) if self.regime else None,
                "boundary": self.boundary, "cell": list(self.cell), "nearest_grid_point": self.nearest,
                "outside": {k: list(v) for k, v in self.outside.items()}}


class Atlas:
    """A loaded atlas: its axes (knob → grid values), the label at each grid point, and its description."""

    def __init__(self, axes: dict[str, np.ndarray], labels: np.ndarray, meta: dict):
        self.axes = axes
        self.labels = labels  # object array of shape (len(axis) for axis in ATLAS_KNOBS)
        self.meta = meta

    @classmethod
    def load(cls, path: Path = DEFAULT_ATLAS) -> Atlas:
        import pyarrow.parquet as pq

        try:
            t = pq.read_table(path)
        except (OSError, ValueError) as exc:
            raise ParameterError(f"cannot read the atlas {path}: {exc}") from None
        raw = (t.schema.metadata or {}).get(META_KEY)
        if raw is None:
            raise ParameterError(f"{path} is not an epg atlas (no {META_KEY.decode()} metadata)")
        meta = json.loads(raw)
        axes = {k: np.asarray(meta["axes"][k], dtype=float) for k in ATLAS_KNOBS}
        labels = np.full([len(axes[k]) for k in ATLAS_KNOBS], None, dtype=object)
        cols = [t.column(KNOBS[k][0]).to_numpy() for k in ATLAS_KNOBS]
        idx = [np.searchsorted(axes[k], c) for k, c in zip(ATLAS_KNOBS, cols, strict=True)]
        labels[tuple(idx)] = np.asarray(t.column("regime").to_pylist(), dtype=object)
        if any(v is None for v in labels.flat):
            raise ParameterError(f"the atlas {path} misses grid points; rerun `epg atlas` to finish it")
        return cls(axes, labels, meta)

    def check_preset(self, preset) -> None:
        """Refuse an atlas computed for other parameters than ``preset``'s (a changed preset: rerun ``epg atlas``)."""
        sha = resolve(preset).sha256
        if self.meta["preset_sha256"] != sha:
            raise ParameterError(f"the atlas was computed for preset {self.meta['preset']!r} with hash "
                                 f"{self.meta['preset_sha256'][:12]}, not this asset's {sha[:12]}: rerun epg atlas")

    def _snap(self, knob: str, value: float) -> float:
        a = self.axes[knob]
        i = int(np.argmin(np.abs(a - value)))
        return float(a[i]) if abs(a[i] - value) <= SNAP * (a[-1] - a[0]) else float(value)

    def range(self, knob: str) -> tuple[float, float]:
        a = self.axes[knob]
        return float(a[0]), float(a[-1])

    def expected(self, point: dict[str, float]) -> Lookup:
        """The expected regime at ``point`` (knob → value, all of :data:`ATLAS_KNOBS`), by the module's rule. A value
        within :data:`SNAP` of an axis's span from a grid value is that grid value (a reading mapped through the
        T-circuit and back lands a rounding error off its node)."""
        point = {k: self._snap(k, point[k]) for k in ATLAS_KNOBS}
        outside = {k: self.range(k) for k in ATLAS_KNOBS
                   if not self.range(k)[0] <= point[k] <= self.range(k)[1]}
        if outside:
            return Lookup(None, False, (), {}, outside)
        corners, frac = [], []
        for k in ATLAS_KNOBS:
            a = self.axes[k]
            hi = int(np.searchsorted(a, point[k], side="left"))
            if a[min(hi, len(a) - 1)] == point[k]:
                corners.append((hi,))
                frac.append(0.0)
            else:
                corners.append((hi - 1, hi))
                frac.append((point[k] - a[hi - 1]) / (a[hi] - a[hi - 1]))
        cell = list(itertools.product(*corners))
        labels = [self.labels[idx] for idx in cell]
        near = nearest_decided(cell, labels, [c[0] for c in corners], frac)
        label = self.labels[near]
        nearest = {k: float(self.axes[k][i]) for k, i in zip(ATLAS_KNOBS, near, strict=True)}
        return Lookup(label, any(c != label for c in labels), tuple(sorted(set(labels))), nearest, {})


def nearest_decided(cell: list[tuple[int, ...]], labels: list[str], low: list[int],
                    frac: list[float]) -> tuple[int, ...]:
    """The grid point of ``cell`` (index tuples, ``labels`` theirs) that answers for a point at fractions ``frac``
    of each axis's spacing above the cell's ``low`` indices, by the module's rule: the nearest decided one, of those
    equally near the least stable class (:data:`RISK`), the higher index among equals; all undecided: the nearest."""
    def distance(idx: tuple[int, ...]) -> float:
        return sum((f if i == lo else 1.0 - f) ** 2 for i, lo, f in zip(idx, low, frac, strict=True))

    decided = [(idx, lab) for idx, lab in zip(cell, labels, strict=True) if lab != UNDECIDED]
    pool = decided or list(zip(cell, labels, strict=True))
    best = min(distance(idx) for idx, _ in pool)
    ties = [(idx, lab) for idx, lab in pool if distance(idx) <= best + 1e-12]
    return max(ties, key=lambda t: (risk(t[1]), t[0]))[0]


def risk(label: str) -> int:
    """A label's place in :data:`RISK` (-1 for the undecided)."""
    cls = regime_class(label)
    return RISK.index(cls) if cls in RISK else -1
