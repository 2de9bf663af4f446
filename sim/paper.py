"""The seed paper's claims (docs/model.md §7), claim by claim, against epg's sweeps: ``epg compare-paper``.

One preset, one method, no tuning per claim: each knob is swept with the labeller's standard lengths from its
baseline (docs/model.md decision 4), forward and backward; a claim is

- **agree** when the claimed class (with its period n, if the paper gives one) covers ≥ 70 % of the sweep
  points inside the claimed range (both branches pooled),
- **partly** when that class appears in the sweep but shifted out of the range or with another n,
- **disagree** when the class does not appear in the sweep at all.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

from sim.labels import LabelOptions
from sim.plots import bifurcation_diagram
from sim.sweep import KNOBS, SweepSpec, baseline, load_sections, run

AGREE_FRACTION = 0.7


@dataclass(frozen=True)
class Claim:
    knob: str
    low: float
    high: float
    regime: str
    period: int | None
    text: str

    def covers(self, value: float) -> bool:
        return self.low <= value <= self.high


#: docs/model.md §7, transcribed. Ranges the paper leaves open ("small current", "larger") are read as the span to
#: the next stated range; point claims ("30 °C period-3") as ±2 units around the point.
CLAIMS: tuple[Claim, ...] = (
    Claim("current", 0.5, 7.0, "chaotic", None, "small current: brief chaos (4 A chaotic)"),
    Claim("current", 7.0, 18.0, "periodic", 1, "7–18 A period-1 (10 A example); abstract: 7–18 A stable"),
    Claim("current", 18.0, 50.0, "chaotic", None, "larger current: chaos again (25 A example)"),
    Claim("voltage", 220.0, 360.0, "periodic", 1, "220–360 V period-1 (300 V example)"),
    Claim("voltage", 380.0, 500.0, "chaotic", None, "above rated 380 V chaotic (400 V example)"),
    Claim("temperature-rise", 10.0, 15.0, "chaotic", None, "10–15 °C chaos"),
    Claim("temperature-rise", 28.0, 32.0, "periodic", 3, "30 °C period-3"),
    Claim("temperature-rise", 42.0, 56.0, "periodic", 2, "42–56 °C period-2 (50 °C)"),
    Claim("temperature-rise", 56.0, 80.0, "chaotic", None, "56–80 °C chaos (65 °C)"),
    Claim("temperature-rise", 80.0, 100.0, "periodic", 3, "80–100 °C period-3 (90 °C)"),
    Claim("wear", 3.0, 8.0, "chaotic", None, "3–8 µm brief chaos (running-in)"),
    Claim("wear", 8.0, 28.0, "periodic", 3, "8–28 µm period-3 (20 µm)"),
    Claim("wear", 28.0, 38.0, "quasi_periodic", None, "28–38 µm triple quasi-periodic (32 µm)"),
    Claim("wear", 38.0, 100.0, "chaotic", None, "> 38 µm long-term chaos (50 µm)"),
    Claim("damping-ratio", 0.02, 0.135, "chaotic", None, "0.02–0.135 chaos (0.04 example)"),
    Claim("damping-ratio", 0.135, 0.18, "periodic", 2, "0.135–0.18 period-2"),
)

#: Mechanisms to weigh where epg and the paper part ways — known before any sweep, not fitted to its result.
CONTEXT = {
    "current": "The current knob moves the regime mainly through the static mesh load F̄ (torque) and, at high "
               "current, the ~20 % speed drop (docs/model.md §4). The paper's 4 A / 10 A captions look swapped "
               "(docs/model.md §7).",
    "voltage": "At fixed load the voltage changes only slip (1400 → 1467 rpm above 300 V) and the motor's "
               "electromagnetic stiffness; a linear-magnetic motor offers no mechanism for chaos above rated "
               "voltage (docs/model.md §2.5; magnetic saturation, not in the paper's text, would be one).",
    "temperature-rise": "Temperature acts only through the backlash; the `paper` preset's effective coefficient "
                        "(1e-5 /K, a reduction on both meshes) is preliminary, so the thresholds are not expected to "
                        "match; the paper's baseline is period-2 here but period-3 in its wear sweep "
                        "(docs/model.md §7).",
    "wear": "Wear opens the backlash by h on both meshes (docs/model.md §3.2); the stiffness loss from wear is small "
            "(1.4 % at 100 µm) and not in this core model. The paper's 32 µm example is captioned QP but "
            "described as chaotic (docs/model.md §7).",
    "damping-ratio": "The paper's own period-2 example at ζ = 0.1 lies inside its stated chaotic range "
                     "(docs/model.md §7).",
}


def judge(claim: Claim, records: list[dict]) -> tuple[str, dict]:
    """Verdict and the composition of epg's labels inside the claimed range."""
    inside = [r for r in records if claim.covers(r[claim.knob])]
    comp = Counter(_label(r) for r in inside)
    exact = sum(1 for r in inside if r["regime"] == claim.regime
                and (claim.period is None or r.get("period") == claim.period))
    if inside and exact / len(inside) >= AGREE_FRACTION:
        return "agree", dict(comp)
    if any(r["regime"] == claim.regime for r in records):
        return "partly", dict(comp)
    return "disagree", dict(comp)


def _label(r: dict) -> str:
    return f"period-{r['period']}" if r["regime"] == "periodic" else r["regime"]


def compare(out: Path, *, preset: str = "paper", points: int = 41, options: LabelOptions | None = None,
            workers: int = 2, progress=None) -> Path:
    """Run the five sweeps into ``out/sweeps`` (resumable) and write ``out/paper-comparison.md``."""
    options = options or LabelOptions()
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    verdicts: dict[str, list[tuple[Claim, str, dict]]] = {}
    for knob, (_, unit, (lo, hi)) in KNOBS.items():
        values = tuple(float(v) for v in _linspace(lo, hi, points))
        spec = SweepSpec(kind="bifurcation", preset=preset, axes=((knob, values),), baseline=asdict(baseline(knob)),
                         options=asdict(options), fresh=False, seed=0)
        sweep_dir = out / "sweeps" / knob
        records = run(spec, sweep_dir, workers=workers, progress=progress)
        bifurcation_diagram(records, load_sections(sweep_dir, records), knob, unit,
                            figures / f"bifurcation-{knob}.png")
        verdicts[knob] = [(c, *judge(c, records)) for c in CLAIMS if c.knob == knob]
    path = out / "paper-comparison.md"
    path.write_text(_markdown(verdicts, preset, points, options))
    return path


def _linspace(lo: float, hi: float, n: int) -> list[float]:
    return [round(lo + (hi - lo) * i / (n - 1), 10) for i in range(n)] if n > 1 else [lo]


def _markdown(verdicts: dict, preset: str, points: int, options: LabelOptions) -> str:
    counts = Counter(v for rows in verdicts.values() for _, v, _ in rows)
    lines = [
        "# The paper, claim by claim",
        "",
        "Generated by `epg compare-paper` — do not edit by hand; rerun the command. "
        f"Preset `{preset}`; each knob swept over the paper's range with {points} values, forward and backward "
        f"continued branches, {options.section_points} section points and a {options.lyapunov_returns}-return "
        "section-map Lyapunov exponent per point; other knobs at docs/model.md decision 4's baseline.",
        "",
        f"**Totals: agree {counts['agree']}, partly {counts['partly']}, disagree {counts['disagree']}** "
        f"(agree: the claimed class covers ≥ {AGREE_FRACTION:.0%} of the points in the claimed range; partly: the "
        "class appears but shifted or with another n; disagree: the class is absent from the sweep).",
        "",
    ]
    for knob, rows in verdicts.items():
        lines += [f"## {knob}", "", f"![bifurcation diagram, {knob}](figures/bifurcation-{knob}.png)", "",
                  "| paper's claim | range | epg inside the range (points) | verdict |", "|---|---|---|---|"]
        for claim, verdict, comp in rows:
            composition = ", ".join(f"{k} {v}" for k, v in sorted(comp.items(), key=lambda kv: -kv[1])) or "no points"
            lines.append(f"| {claim.text} | {claim.low:g}–{claim.high:g} | {composition} | **{verdict}** |")
        lines += ["", f"Context: {CONTEXT[knob]}", ""]
    return "\n".join(lines)
