"""Windows scored against a sensor's ground-truth timeline (``epg sensor --truth``): a window's place in the
scenario is its first sample's index on the asset's clock over the stream's rate, after the sensor's lead-in (the
timeline's ``lead_in_s``, simulated but never sent) — the sensor's FirstSample counts from its first frame, so the
monitor (or ``epg record``) must hear the stream from its first frame: start it
before the sensor. Frame timestamps would not do: a window's start time is read back from its latest block's stamp
on the assumption of real time, which ``--speed`` and the solver's slips break. Per stretch, the windows that
lie wholly where the stretch's label holds (from the labeller's ``holds_from_s`` to ``holds_until_s``, the stretch's
end unless a check along the stream disagreed: :func:`sim.scenario.confirmed`) are the
steady ones — covered (classified, not ``unknown``) and agreeing — and the rest, inside a transient or across a
stretch boundary, are scored apart; beside them, ``epg evaluate``'s accuracy on covered windows at the sensor's
SNR and its bound: that accuracy less two standard deviations of the agreement a stream of as many covered windows
would show if its windows were classified that well — the folds' spread (from evaluate's per-fold confusion
matrices) and the stream's own binomial spread sqrt(a (1 − a) / n) together. (A bound from the folds alone fails an
honest stream by chance: at the shipped model's 70 dB figure, 0.978 with fold std 0.017, it is 0.944, which 25
windows classified at exactly 0.978 miss with probability 0.10 — they agree 23 times or fewer.) Windows that
overlap are not independent, so the binomial term is the smallest the stream's spread can be."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from sim.params import ParameterError
from sim.scenario import SCORED  # noqa: F401 — truth regimes a window can be scored against

#: The evaluation the shipped model's figures come from (a checkout's docs; absent from a wheel).
DEFAULT_EVALUATION = Path(__file__).resolve().parents[2] / "docs" / "classifier" / "evaluation" / "evaluation.json"


def read_timeline(path: Path) -> dict:
    path = Path(path)
    try:
        timeline = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ParameterError(f"--truth {path}: cannot read the timeline ({exc})") from None
    for key in ("wall_start_s", "speed", "stretches", "node"):
        if key not in timeline:
            raise ParameterError(f"--truth {path}: not a sensor timeline (no {key!r})")
    if timeline["wall_start_s"] is None:
        raise ParameterError(f"--truth {path}: the sensor never started its clock")
    return timeline


def evaluation_figure(path: Path | None, snr_db: float | None, covered: int | None = None) -> dict | None:
    """``epg evaluate``'s classifier accuracy on covered windows at ``snr_db`` (None: clean), its fold standard
    deviation and the bound for a stream of ``covered`` covered windows (None: the folds' spread alone); None
    when the file or that SNR is missing."""
    path = DEFAULT_EVALUATION if path is None else Path(path)
    try:
        ev = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    key = "clean" if snr_db is None else f"{snr_db:g} dB"
    c = ev.get("snr", {}).get(key, {}).get("classifier")
    if not c:
        return None
    per_fold = []
    for cm in c["confusion_per_fold"]:
        m = np.asarray(cm, dtype=float)[:, :-1]  # the last column is "unknown": not covered
        per_fold.append(np.trace(m) / m.sum() if m.sum() else np.nan)
    std = float(np.nanstd(per_fold))
    acc = c["accuracy_covered"]
    windows_std = math.sqrt(acc * (1 - acc) / covered) if covered else 0.0
    bound_std = math.hypot(std, windows_std)
    return {"evaluation": str(path), "snr": key, "accuracy_covered": acc, "accuracy_fold_std": std,
            "windows": covered, "windows_std": windows_std, "bound_std": bound_std, "bound": acc - 2 * bound_std,
            "coverage": c["coverage"]}


def window_start_s(result: dict, lead_in_s: float = 0.0) -> float:
    """A window's start on the scenario's clock: its first sample over the stream's rate after the sensor's lead-in
    (its sample clock starts at the scenario's t = ``lead_in_s``; frame timestamps would not do, under ``--speed``
    or slips)."""
    return lead_in_s + result["start_sample"] / result["fs_hz"]


def score(results: list[dict], timeline: dict, window_s: float, evaluation: Path | None = None) -> dict:
    """Per stretch and in total: windows, steady (inside the held label), covered and agreeing among them, and the
    transient windows apart; ``evaluation`` (``epg evaluate``'s JSON) for the figure to compare with."""
    stretches = timeline["stretches"]
    rows = {t["index"]: {"stretch": t["index"] + 1, "name": t.get("name", ""), "truth": t.get("regime", "error"),
                         "period": t.get("period"), "holds_from_s": t.get("holds_from_s"),
                         "holds_until_s": t.get("holds_until_s"), "end_s": t.get("end_s"), "windows": 0,
                         "steady": 0, "covered": 0, "agree": 0, "transient": 0, "transient_covered": 0,
                         "transient_agree": 0, "refused": 0, "predicted": {}} for t in stretches}
    outside = 0
    lead_in_s = timeline.get("lead_in_s", 0.0)
    for r in results:
        if r["asset"] != timeline["node"]:
            continue
        a = window_start_s(r, lead_in_s)
        b = a + window_s
        mid = 0.5 * (a + b)
        truth = next((t for t in stretches if "start_s" in t and t["start_s"] <= mid < t["end_s"]), None)
        if truth is None:
            outside += 1
            continue
        row = rows[truth["index"]]
        row["windows"] += 1
        p = r.get("prediction")
        label = p["label"] if p else "refused"
        row["predicted"][label] = row["predicted"].get(label, 0) + 1
        if p is None:
            row["refused"] += 1
            continue
        held, until = truth.get("holds_from_s"), truth.get("holds_until_s") or truth["end_s"]
        steady = held is not None and a >= held - 1e-6 and b <= until + 1e-6
        prefix = "" if steady else "transient_"
        if not steady:
            row["transient"] += 1
        else:
            row["steady"] += 1
        if label != "unknown" and truth.get("regime") in SCORED:
            row[prefix + "covered"] += 1
            row[prefix + "agree"] += int(label == truth["regime"])
    out = list(rows.values())
    for row in out:
        row["agreement"] = row["agree"] / row["covered"] if row["covered"] else None
        row["transient_agreement"] = (row["transient_agree"] / row["transient_covered"]
                                      if row["transient_covered"] else None)
    total = {k: sum(r[k] for r in out) for k in ("windows", "steady", "covered", "agree", "transient",
                                                  "transient_covered", "transient_agree", "refused")}
    total["agreement"] = total["agree"] / total["covered"] if total["covered"] else None
    total["transient_agreement"] = (total["transient_agree"] / total["transient_covered"]
                                    if total["transient_covered"] else None)
    snr = timeline.get("sensor", {}).get("current_snr_db")
    figure = evaluation_figure(evaluation, snr, total["covered"])
    if figure is not None and total["agreement"] is not None:
        figure["holds"] = total["agreement"] >= figure["bound"]
    return {"stretches": out, "total": total, "outside": outside, "snr_db": snr, "evaluate": figure}


def lines(s: dict) -> list[str]:
    """The score as a table for the terminal."""
    def pct(x: float | None) -> str:
        return "-" if x is None else f"{x:.3f}"

    out = ["stretch | truth (holds from s) | windows | steady covered/agree | agreement | transient covered/agree "
           "| transient agreement | refused | predicted"]
    for r in s["stretches"]:
        truth = r["truth"] + (f" {r['period']}" if r.get("period") else "")
        held = "never" if r["holds_from_s"] is None else f"{r['holds_from_s']:.2f}"
        if r["holds_from_s"] is not None and r.get("holds_until_s") is not None and r["holds_until_s"] < r["end_s"]:
            held += f"-{r['holds_until_s']:.2f}"
        predicted = ", ".join(f"{k} {v}" for k, v in sorted(r["predicted"].items()))
        out.append(f"{r['stretch']} {r['name']} | {truth} ({held}) | {r['windows']} | {r['covered']}/{r['agree']} | "
                   f"{pct(r['agreement'])} | {r['transient_covered']}/{r['transient_agree']} | "
                   f"{pct(r['transient_agreement'])} | {r['refused']} | {predicted}")
    t = s["total"]
    out.append(f"total | | {t['windows']} | {t['covered']}/{t['agree']} | {pct(t['agreement'])} | "
               f"{t['transient_covered']}/{t['transient_agree']} | {pct(t['transient_agreement'])} | {t['refused']} |")
    e = s["evaluate"]
    snr = "clean" if s["snr_db"] is None else f"{s['snr_db']:g} dB"
    if e is None:
        out.append(f"epg evaluate: no figure at {snr} (no evaluation.json, or not at that SNR)")
    else:
        verdict = "" if "holds" not in e else (" — holds" if e["holds"] else " — does NOT hold")
        out.append(f"epg evaluate at {e['snr']}: accuracy on covered windows {e['accuracy_covered']:.3f} "
                   f"(fold std {e['accuracy_fold_std']:.3f}, {e['windows'] or 0} windows' std "
                   f"{e['windows_std']:.3f}; bound {e['bound']:.3f}){verdict}")
    return out


def verdict_score(results: list[dict], timeline: dict) -> dict:
    """The asset's sequential verdicts (:mod:`monitor.sequential`, each result's ``verdict``) against the
    timeline: the time its first verdict took; per change of the truth regime (consecutive stretches of known
    regimes that differ, uncertain stretches between them skipped; at the new regime's stretch start, the
    simulator's change) the first reported change to the new regime before the next one, and its delay; the
    false changes — reported where the truth regime is known, to another regime than it, or to it again after
    it was already reported in the same stretch run — per hour of known-regime time; and how long the standing
    verdict agreed with the known truth regime, and disagreed (a wrong verdict is not a change)."""
    mine = [r for r in results if r["asset"] == timeline["node"] and r.get("verdict")]
    runs: list[dict] = []  # consecutive known stretches of one regime
    for t in timeline["stretches"]:
        if t.get("regime") not in SCORED or "start_s" not in t:
            continue
        if runs and runs[-1]["regime"] == t["regime"] and runs[-1]["end_s"] == t["start_s"]:
            runs[-1]["end_s"] = t["end_s"]
        else:
            runs.append({"regime": t["regime"], "start_s": t["start_s"], "end_s": t["end_s"]})
    reported = [r["verdict"]["change"] for r in mine if r["verdict"]["change"]]
    first = next((r["verdict"] for r in mine if r["verdict"]["verdict"] is not None), None)
    changes = []
    for before, after, following in zip(runs, runs[1:], [*runs[2:], None], strict=False):
        if before["regime"] == after["regime"]:
            continue
        until = math.inf if following is None else following["start_s"]
        hit = next((c for c in reported if after["start_s"] <= c["t_s"] < until and c["to"] == after["regime"]),
                   None)
        changes.append({"from": before["regime"], "to": after["regime"], "at_s": after["start_s"],
                        "reported_s": None if hit is None else hit["t_s"],
                        "delay_s": None if hit is None else hit["t_s"] - after["start_s"]})
    # How long the standing verdict agreed with the truth: each result's verdict holds until the next result.
    agree_s = wrong_s = 0.0
    for r, nxt in zip(mine, mine[1:], strict=False):
        a, b = window_start_s(r), window_start_s(nxt)
        run = next((x for x in runs if x["start_s"] <= a < x["end_s"]), None)
        if run is not None and r["verdict"]["verdict"] is not None:
            if r["verdict"]["verdict"] == run["regime"]:
                agree_s += b - a
            else:
                wrong_s += b - a
    false, known_s = 0, sum(r["end_s"] - r["start_s"] for r in runs)
    for run in runs:
        inside = [c for c in reported if run["start_s"] <= c["t_s"] < run["end_s"]]
        right = [c for c in inside if c["to"] == run["regime"]]
        false += len(inside) - min(len(right), 1)
    return {"first_verdict": None if first is None else first["verdict"],
            "first_confident_after_s": None if first is None else first["confident_after_s"],
            "changes": changes, "reported_changes": len(reported), "false_changes": false,
            "known_regime_s": known_s, "verdict_agrees_s": agree_s, "verdict_wrong_s": wrong_s,
            "false_changes_per_hour": false / (known_s / 3600) if known_s > 0 else None}


def verdict_lines(v: dict) -> list[str]:
    """:func:`verdict_score` for the terminal."""
    head = ("no confident verdict" if v["first_verdict"] is None else
            f"first verdict {v['first_verdict']} after {v['first_confident_after_s']:.1f} s")
    out = [f"sequential verdict: {head}; {v['reported_changes']} changes reported, {v['false_changes']} false in "
           f"{v['known_regime_s']:.0f} s of known regime; the verdict agreed with the truth for "
           f"{v['verdict_agrees_s']:.1f} s of it, disagreed for {v['verdict_wrong_s']:.1f} s"]
    for c in v["changes"]:
        seen = ("not reported" if c["reported_s"] is None else
                f"reported at {c['reported_s']:.2f} s (delay {c['delay_s']:.2f} s)")
        out.append(f"  truth change {c['from']} -> {c['to']} at {c['at_s']:.2f} s: {seen}")
    return out
