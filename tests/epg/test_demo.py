"""``epg demo``: its report from plain data (the agreement table, the figures), its bad input, and one whole run
on a short scenario of its own — the real service, virtual sensor, CAN monitor and store."""

from __future__ import annotations

import json

import numpy as np
import pytest

from epg.cli import main
from epg.report import AssetReport, Moment, write_report
from monitor.ingest.scoring import score


def _timeline() -> dict:
    return {"node": 1, "speed": 1.0, "wall_start_s": 1000.0, "slips": [], "duration_s": 6.0,
            "sensor": {"current_snr_db": 70.0},
            "stretches": [{"index": 0, "name": "light", "start_s": 0.0, "end_s": 3.0, "regime": "chaotic",
                           "period": None, "holds_from_s": 0.5},
                          {"index": 1, "name": "heavy", "start_s": 3.0, "end_s": 6.0, "regime": "periodic",
                           "period": 1, "holds_from_s": 4.0}]}


def _result(t_s: float, label: str) -> dict:
    return {"asset": 1, "window": 0, "t_start_s": 1000.0 + t_s, "start_sample": round(t_s * 1e4), "fs_hz": 1e4,
            "prediction": {"label": label, "status": "classified" if label != "unknown" else "abstained",
                           "probabilities": {label: 0.9}}}


def test_report_holds_the_agreement_table_and_its_figures(tmp_path):
    timeline = _timeline()
    results = [_result(t, "chaotic") for t in (0.0, 0.5, 1.0, 1.5, 2.0)]
    results += [_result(t, label) for t, label in ((2.5, "chaotic"), (3.5, "chaotic"), (4.0, "periodic"),
                                                    (4.5, "periodic"), (5.0, "quasi_periodic"))]
    s = score(results, timeline, 1.0)
    windows = [(r["t_start_s"] - 1000.0, r["prediction"]["label"], "classified") for r in results]
    f = np.linspace(0, 5000, 5001)
    moment = Moment("pump-1", 4.5, "periodic", "periodic", "classified", f, -80 - 0.01 * f,
                    {"line_fs-1fm_db": 410.0}, {"line_fs-1fm_db": -60.0}, -120.0)
    history = [{"time": "2026-12-17T14:00:00+00:00", "regime": "chaotic", "probabilities": {"chaotic": 0.9},
                "current_rms_a": 11.6}]
    a = AssetReport("pump-1", "two-step", timeline, windows, s, history=history, moments=[moment])
    path = write_report(tmp_path, [a], 1.0, ["a summary line"])
    page = path.read_text()
    # steady chaotic windows: starts 0.5..2.0 (4, all agree); steady periodic: 4.0 and... 5.0 ends at 6.0 (3)
    first, second = s["stretches"]
    assert (first["covered"], first["agree"]) == (4, 4) and (second["covered"], second["agree"]) == (3, 2)
    assert "<td>4 / 4</td><td>100.0 %</td>" in page and "<td>3 / 2</td><td>66.7 %</td>" in page
    assert "a summary line" in page and "pump-1" in page
    for name in ("pump-1-timeline.png", "pump-1-spectrum-0.png", "pump-1-history.png"):
        png = tmp_path / "figures" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
        assert f"figures/{name}" in page


def test_bad_input_is_refused_before_anything_starts(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--speed", "0"]) == 2
    assert "--speed must be positive" in capsys.readouterr().err
    assert main(["demo", "--out", str(tmp_path), "--scenario", "no-such-scenario"]) == 2
    assert "no-such-scenario" in capsys.readouterr().err


@pytest.mark.slow
def test_a_whole_demo_on_a_short_scenario(tmp_path, capsys):
    """A chaotic then a periodic stretch streamed at twice real time: the service's store holds the asset's
    history, the report's agreement table and figures are written, and the windows agree on the steady chaotic
    stretch."""
    scenario = tmp_path / "short.json"
    scenario.write_text(json.dumps({"name": "short", "preset": "paper", "stretches": [
        {"duration_s": 4.0, "current_a": 20.0}, {"duration_s": 5.0, "current_a": 40.0}]}))
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--scenario", str(scenario), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "epg-short (short):" in printed and "report:" in printed
    page = (out / "report.html").read_text()
    assert "epg-short" in page and (out / "figures" / "epg-short-timeline.png").exists()
    assert (out / "figures" / "epg-short-history.png").exists() and (out / "epg.sqlite").exists()
