"""The demo's report: ``report.html`` with its PNG figures — each asset's regime over time against the simulator's
own labels, the stator-current spectrum at chosen moments with the lines that decided, the asset's history as the
service stored it — and one table of agreement with the simulator's labels.

Plain data in (the sensor's timeline, the monitor's window results, :func:`monitor.ingest.scoring.score`'s table,
the service's history rows, :class:`Moment` spectra); figures by matplotlib in the project's regime colours.
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np

from sim.plots import REGIME_COLORS, plt  # sim.plots selects the headless backend before pyplot loads

#: The regimes' rows in the timeline figure, bottom to top.
REGIME_ROWS = ("unknown", "periodic", "quasi_periodic", "chaotic")


@dataclass(frozen=True)
class Moment:
    """One window's current spectrum (dB re the fundamental) kept for the report, with what was said of it and the
    frequencies of the lines the features read (f_s ± r·f_mesh): ``lines_hz`` maps a line's name to its frequency
    and ``lines_db`` to its level."""

    asset_id: str
    t_s: float
    truth: str
    label: str
    status: str
    freq_hz: np.ndarray
    level_db: np.ndarray
    lines_hz: dict[str, float]
    lines_db: dict[str, float]
    noise_floor_db: float


@dataclass
class AssetReport:
    """What the report shows of one asset: ``windows`` are (scenario time of the window's start, label, status)."""

    asset_id: str
    scenario: str
    timeline: dict
    windows: list[tuple[float, str, str]]
    score: dict
    history: list[dict] = field(default_factory=list)
    moments: list[Moment] = field(default_factory=list)


def _label_name(label: str) -> str:
    return label.replace("_", "-")


def timeline_figure(a: AssetReport, window_s: float, path: Path) -> Path:
    """Regime over scenario time: the simulator's label per stretch as a band (hatched until it holds), each
    window's verdict as a bar at its regime's row."""
    fig, ax = plt.subplots(figsize=(11, 3.2), constrained_layout=True)
    top = len(REGIME_ROWS)
    for s in a.timeline["stretches"]:
        if "start_s" not in s:
            continue
        colour = REGIME_COLORS.get(s["regime"], REGIME_COLORS["uncertain"])
        held = s["end_s"] if s.get("holds_from_s") is None else s["holds_from_s"]
        ax.axvspan(s["start_s"], held, ymin=0.9, ymax=1.0, facecolor="white", edgecolor=colour, hatch="///", lw=0)
        ax.axvspan(held, s["end_s"], ymin=0.9, ymax=1.0, color=colour, lw=0)
        ax.axvline(s["start_s"], color="0.6", lw=0.6, ls=":")
        ax.text(0.5 * (s["start_s"] + s["end_s"]), top + 0.15, s.get("name") or _label_name(s["regime"]),
                ha="center", va="bottom", fontsize=7)
    for t, label, _status in a.windows:
        row = REGIME_ROWS.index(label) if label in REGIME_ROWS else 0
        ax.broken_barh([(t, window_s)], (row - 0.3, 0.6), color=REGIME_COLORS.get(label, "0.5"), alpha=0.55, lw=0)
    ax.set_yticks(range(top), [_label_name(r) for r in REGIME_ROWS])
    ax.set_ylim(-0.6, top + 0.6)
    ax.set_xlim(0, a.timeline["duration_s"])
    ax.set_xlabel("scenario time (s)")
    ax.set_title(f"{a.asset_id} ({a.scenario}): the monitor's verdict per window; top band: the simulator's label "
                 "(hatched: transient)", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def spectrum_figure(m: Moment, path: Path, span_hz: float = 1000.0) -> Path:
    """The current spectrum around the fundamental with the lines f_s ± r·f_mesh marked and the noise floor."""
    fig, ax = plt.subplots(figsize=(7.5, 3.4), constrained_layout=True)
    keep = m.freq_hz <= span_hz
    ax.plot(m.freq_hz[keep], m.level_db[keep], lw=0.6, color="0.25")
    ax.axhline(m.noise_floor_db, color="0.5", ls="--", lw=0.8, label="noise floor")
    colour = REGIME_COLORS.get(m.label, "0.3")
    for name, f in m.lines_hz.items():
        if 0 < f <= span_hz:
            ax.plot([f], [m.lines_db[name]], "v", color=colour, ms=5)
            ax.annotate(name.removeprefix("line_").removesuffix("_db"), (f, m.lines_db[name]), fontsize=6,
                        rotation=90, xytext=(0, 6), textcoords="offset points", ha="center", va="bottom")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("dB re fundamental")
    ax.set_title(f"{m.asset_id} at t = {m.t_s:.1f} s: simulator {_label_name(m.truth)}, monitor "
                 f"{_label_name(m.label)} ({m.status})", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def history_figure(a: AssetReport, path: Path) -> Path:
    """The asset's stored history: regime and top probability over wall-clock time, and the RMS current."""
    rows = [r for r in a.history if r.get("time")]
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(11, 3.8), sharex=True, constrained_layout=True)
    times = [datetime.fromisoformat(r["time"]) for r in rows]
    for t, r in zip(times, rows, strict=True):
        p = max((r.get("probabilities") or {}).values(), default=np.nan)
        ax.plot([t], [p], "o", ms=3, color=REGIME_COLORS.get(r["regime"], "0.5"))
    ax.set_ylabel("top probability")
    ax.set_ylim(0, 1.05)
    bx.plot(times, [r.get("current_rms_a") or np.nan for r in rows], lw=0.8, color="0.2")
    bx.set_ylabel("RMS current (A)")
    bx.set_xlabel("time (UTC)")
    ax.set_title(f"{a.asset_id}: its history in the service's store ({len(rows)} windows)", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"


def _agreement_table(assets: list[AssetReport]) -> str:
    head = ("<tr><th>asset</th><th>stretch</th><th>simulator's label</th><th>holds from (s)</th><th>windows</th>"
            "<th>steady covered / agreeing</th><th>agreement</th><th>transient covered / agreeing</th>"
            "<th>monitor said</th></tr>")
    body = []
    for a in assets:
        for r in a.score["stretches"]:
            said = ", ".join(f"{_label_name(k)} {v}" for k, v in sorted(r["predicted"].items()))
            held = "never" if r["holds_from_s"] is None else f"{r['holds_from_s']:.2f}"
            truth = _label_name(r["truth"]) + (f" (period {r['period']})" if r.get("period") else "")
            body.append(f"<tr><td>{html.escape(a.asset_id)}</td><td>{r['stretch']} {html.escape(r['name'])}</td>"
                        f"<td>{html.escape(truth)}</td><td>{held}</td><td>{r['windows']}</td>"
                        f"<td>{r['covered']} / {r['agree']}</td><td>{_pct(r['agreement'])}</td>"
                        f"<td>{r['transient_covered']} / {r['transient_agree']}</td><td>{html.escape(said)}</td></tr>")
        t = a.score["total"]
        body.append(f"<tr class='total'><td>{html.escape(a.asset_id)}</td><td>all</td><td></td><td></td>"
                    f"<td>{t['windows']}</td><td>{t['covered']} / {t['agree']}</td><td>{_pct(t['agreement'])}</td>"
                    f"<td>{t['transient_covered']} / {t['transient_agree']}</td><td></td></tr>")
    return f"<table>{head}{''.join(body)}</table>"


def _evaluate_line(a: AssetReport) -> str:
    e, t = a.score.get("evaluate"), a.score["total"]
    if e is None:
        return f"{html.escape(a.asset_id)}: no <code>epg evaluate</code> figure at this SNR to compare with."
    holds = "" if "holds" not in e else (" — <b>holds</b>" if e["holds"] else " — <b>does not hold</b>")
    return (f"{html.escape(a.asset_id)}: agreement on {t['covered']} steady covered windows {_pct(t['agreement'])}; "
            f"<code>epg evaluate</code> at {html.escape(e['snr'])}: {_pct(e['accuracy_covered'])} on covered "
            f"windows, fold standard deviation {_pct(e['accuracy_fold_std'])}, the {t['covered']} windows' binomial "
            f"{_pct(e['windows_std'])}, bound (minus two of both) {_pct(e['bound'])}{holds}")


STYLE = ("body{font-family:system-ui,sans-serif;max-width:1150px;margin:2em auto;color:#222}"
         "table{border-collapse:collapse;font-size:0.85em}td,th{border:1px solid #ccc;padding:3px 7px;"
         "text-align:left}tr.total td{font-weight:bold;background:#f4f4f4}img{max-width:100%}"
         "code{background:#f4f4f4;padding:0 3px}")


def write_report(out: Path, assets: list[AssetReport], window_s: float, summary: list[str]) -> Path:
    """Write ``out/report.html`` and its figures under ``out/figures/``; returns the report's path."""
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    parts = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>epg demo report</title>"
             f"<style>{STYLE}</style></head><body><h1>epg demo report</h1>",
             "<ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in summary) + "</ul>",
             "<h2>Agreement with the simulator's labels</h2>",
             "<p>Steady windows lie wholly where the stretch's label holds (after the labeller's stationarity check "
             "says its transient has passed); covered: classified, not <i>unknown</i>. Transient windows are "
             "scored apart.</p>", _agreement_table(assets),
             "<ul>" + "".join(f"<li>{_evaluate_line(a)}</li>" for a in assets) + "</ul>"]
    for a in assets:
        parts.append(f"<h2>{html.escape(a.asset_id)}: {html.escape(a.scenario)}</h2>")
        png = timeline_figure(a, window_s, figures / f"{a.asset_id}-timeline.png")
        parts.append(f"<img src='figures/{png.name}' alt='regime over time of {html.escape(a.asset_id)}'>")
        for k, m in enumerate(a.moments):
            png = spectrum_figure(m, figures / f"{a.asset_id}-spectrum-{k}.png")
            parts.append(f"<img src='figures/{png.name}' alt='current spectrum of {html.escape(a.asset_id)} at "
                         f"{m.t_s:.1f} s'>")
        if a.history:
            png = history_figure(a, figures / f"{a.asset_id}-history.png")
            parts.append(f"<img src='figures/{png.name}' alt='stored history of {html.escape(a.asset_id)}'>")
    parts.append("</body></html>")
    path = out / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
