"""Sequential verdicts (monitor/sequential.py) on a dataset's long records (issue 23): per SNR, the time to a
confident verdict, the wrong verdicts and the false changes per hour on stationary records, and the delay of a
change between two operating points of different regimes.

Run: python3 bench/sequential_verdicts.py DATASET [MODEL.skops]  (a dataset of long records, e.g. ``epg dataset
--window 16``; the shipped model by default). Each trainable record, clean and in the noise realisations of
``epg score`` at 70, 50 and 30 dB, is cut into the model's 1 s windows at the CAN monitor's hop (0.5 s), each
classified (``classify_window``), and the class probabilities run through the filter in order: a stationary
stretch ("stationary h" counts every record, noise realisations included; "signal h" the distinct simulated
signal, one record's length per operating point: the noise draws of one point share its motion). Changes: each
record's windows followed by those of another record of another regime (the next such in
dataset order), the truth change at the second's first window; the delay is from there to the reported change.
The filter's settings are monitor.sequential's defaults; ``EPG_CONFIDENCE`` and ``EPG_MEAN_DWELL_S`` override them
(a sensitivity check, not a tuning: the figures of the defaults are the ones to quote). Plain printed figures, no
assertions.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from monitor.classifier import classify_window, load_model
from monitor.models import DEFAULT_MODEL
from monitor.sequential import CONFIDENCE, MEAN_DWELL_S, FilterSettings, run_filter
from monitor.training import labelled_from_dataset, training_set
from monitor.window import Window

SNRS = (None, 70.0, 50.0, 30.0)
HOP_S, WINDOW_S = 0.5, 1.0


def _windows(w: Window) -> list[Window]:
    n, hop = int(WINDOW_S * w.fs_hz), int(HOP_S * w.fs_hz)
    return [Window(w.current_a[k: k + n], None if w.voltage_v is None else w.voltage_v[k: k + n], w.fs_hz, w.asset)
            for k in range(0, w.n_samples - n + 1, hop)]


def main(dataset: Path, model_path: Path) -> None:
    model = load_model(model_path)
    data = labelled_from_dataset(dataset)
    settings = FilterSettings(mean_dwell_s=float(os.environ.get("EPG_MEAN_DWELL_S", MEAN_DWELL_S)),
                              confidence=float(os.environ.get("EPG_CONFIDENCE", CONFIDENCE)))
    print(f"{dataset}: {len(data.at_snr(None))} clean records of {data.windows[0].duration_s:g} s; filter: mean "
          f"dwell {settings.mean_dwell_s:g} s, confidence {settings.confidence:g}, evidence floor "
          f"{settings.evidence_floor:g}; windows of {WINDOW_S:g} s every {HOP_S:g} s; stated change-delay bound "
          f"(confident windows) {settings.change_delay_bound_s(HOP_S, WINDOW_S):.1f} s")
    print("| SNR | records | stationary h (signal h) | confident verdict: share of records, time median [p90] s | "
          "verdict right | false changes (per h; per signal h) | changes: reported, right | delay median [p90, max] "
          "s |")
    print("|---|---|---|---|---|---|---|---|")
    for snr in SNRS:
        s = training_set(data, [snr], 0, 1 if snr is None else 3)
        regimes = s.regimes
        probs = [[classify_window(model, x).probabilities for x in _windows(w)] for w in s.windows]
        hours, false, times, right, confident = 0.0, 0, [], 0, 0
        for p, truth in zip(probs, regimes, strict=True):
            states, f = run_filter(p, HOP_S, WINDOW_S, settings)
            hours += (len(p) - 1) * HOP_S / 3600 + WINDOW_S / 3600
            false += len(f.changes)
            first = next((x for x in states if x["verdict"] is not None), None)
            if first is not None:
                confident += 1
                times.append(first["confident_after_s"])
                right += states[-1]["verdict"] == truth
        delays, reported, correct = [], 0, 0
        for i, truth in enumerate(regimes):
            j = next((j for j in [*range(i + 1, len(regimes)), *range(i)] if regimes[j] != truth), None)
            if j is None:
                continue
            states, f = run_filter(probs[i] + probs[j], HOP_S, WINDOW_S, settings)
            at = len(probs[i]) * HOP_S
            after = [c for c in f.changes if c.t_s > at]
            if after:
                reported += 1
                correct += after[0].after == regimes[j]
                delays.append(after[0].t_s - at)
        t = np.array(times) if times else np.array([np.nan])
        d = np.array(delays) if delays else np.array([np.nan])
        name = "clean" if snr is None else f"{snr:g} dB"
        signal_h = np.unique(s.points).size * s.windows[0].duration_s / 3600
        print(f"| {name} | {len(probs)} | {hours:.2f} ({signal_h:.2f}) | {confident / len(probs):.2f}, "
              f"{np.median(t):.1f} [{np.percentile(t, 90):.1f}] | {right}/{confident} | {false} ({false / hours:.1f}; "
              f"{false / signal_h:.1f}) | "
              f"{reported}/{len(probs)}, {correct} | {np.median(d):.1f} [{np.percentile(d, 90):.1f}, "
              f"{np.max(d):.1f}] |", flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else DEFAULT_MODEL)
