"""How far chaos's broadband floor can be read under heavy noise (issue 23's 30 dB target): the best a broadband
energy detector does at telling chaotic records from regular ones, per record length.

Run: python3 bench/broadband_detectability.py DATASET [--record-s 4,16] [--snr-db 30] [--band 55:400]
(a dataset of long records, ``epg dataset --window T``; plain printed figures, no assertions). For each operating
point's first clean record, cut to T s, one noise realisation at the SNR (the sensor model's white noise,
monitor.training.with_noise): the record's 1 s Hann segments, half-overlapping (the feature step's segments,
monitor.analysis.segment_spectra), each phase's power re its fundamental averaged over the segments (Welch's
estimate: the most steadying a broadband level can get from T s); in the band, less ±4 Hz around each supply
harmonic and less the bins over 4 times the band's median (the lines: a chaotic floor is a continuum), the mean
level against the mean of the noise band (0.5–0.8 Nyquist, where the motor puts nothing): the excess in dB. A
chaotic record's continuum lifts it; a regular record's stays at 0 dB but for the estimate's scatter.

Printed per class and T: the excess's 5th, 50th and 95th percentiles, and the chaotic-vs-regular F1 of a threshold
on it: chosen on all the points (in-sample, an upper bound of what this statistic can do) and chosen on one half
of the points and scored on the other (both ways, pooled). The classifier's floors are medians over narrower bands,
which scatter more: this is an upper bound of the broadband floor's evidence, not of a model's.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from monitor.analysis import NOISE_BAND, current_spectrum, segment_spectra, window_rows
from monitor.training import labelled_from_dataset, with_noise


def excess_db(window, band_hz: tuple[float, float]) -> float:
    """The band's mean level over the noise band's (dB) in the record's Welch estimate (see the module docstring)."""
    spec = current_spectrum(window, window_rows(window))
    seg = segment_spectra(spec, window.fs_hz, 1.0)
    k = window.phases.shape[1]
    power = seg.power_rel.reshape(k, seg.segments, -1).mean(axis=1)  # (phases, bins): Welch per phase
    f = np.arange(power.shape[1]) * seg.df_hz
    harmonics = np.arange(1, int(f[-1] / spec.fundamental_hz) + 2) * spec.fundamental_hz
    clear = np.min(np.abs(f[:, None] - harmonics[None, :]), axis=1) > 4.0
    in_band = power[:, (f >= band_hz[0]) & (f <= band_hz[1]) & clear]
    continuum = in_band < 4 * np.median(in_band, axis=1, keepdims=True)
    nyquist = window.fs_hz / 2
    noise = power[:, (f >= NOISE_BAND[0] * nyquist) & (f <= NOISE_BAND[1] * nyquist)].mean()
    return float(10 * np.log10(in_band[continuum].mean() / noise))


def best_threshold(x: np.ndarray, chaotic: np.ndarray) -> float:
    """The threshold on ``x`` (chaotic above) of the highest F1 on these points."""
    candidates = np.unique(x)
    return float(max(candidates, key=lambda t: f1(x > t, chaotic)))


def f1(said: np.ndarray, chaotic: np.ndarray) -> float:
    return float(2 * np.sum(said & chaotic) / max(np.sum(said) + np.sum(chaotic), 1))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dataset", type=Path)
    p.add_argument("--record-s", default="4,16", help="record lengths, s (4,16)")
    p.add_argument("--snr-db", type=float, default=30.0)
    p.add_argument("--band", default="55:400", help="band, Hz (55:400: over the fundamental's skirt)")
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args()
    band = tuple(float(v) for v in args.band.split(":"))
    print(f"{args.dataset}, {args.snr_db:g} dB, band {band[0]:g}–{band[1]:g} Hz: excess of the continuum over the "
          "noise band, dB")
    print("| T s | class | points | p5 | p50 | p95 | F1 chaotic-vs-regular: in-sample threshold | split halves |")
    print("|---|---|---|---|---|---|---|---|")
    for record_s in (float(v) for v in args.record_s.split(",")):
        data = labelled_from_dataset(args.dataset, record_s)
        clean = np.flatnonzero(np.isnan(data.snr_db))
        _, first = np.unique(data.points[clean], return_index=True)  # one record per point: points are the trials
        rows = clean[np.sort(first)]
        regimes = data.regimes[rows]
        x = np.array([excess_db(with_noise(data.windows[i], args.snr_db, (args.seed, int(i))), band) for i in rows])
        chaotic = regimes == "chaotic"
        inside = f1(x > best_threshold(x, chaotic), chaotic)
        half = np.arange(x.size) % 2 == 0
        said = np.empty(x.size, dtype=bool)
        for fit, test in ((half, ~half), (~half, half)):
            said[test] = x[test] > best_threshold(x[fit], chaotic[fit])
        split = f1(said, chaotic)
        for c in ("chaotic", "periodic", "quasi_periodic"):
            v = x[regimes == c]
            if v.size:
                print(f"| {record_s:g} | {c} | {v.size} | {np.percentile(v, 5):.3f} | {np.median(v):.3f} | "
                      f"{np.percentile(v, 95):.3f} | {inside:.3f} | {split:.3f} |", flush=True)


if __name__ == "__main__":
    main()
