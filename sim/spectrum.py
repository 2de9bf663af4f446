"""Spectra of sampled signals: levels in dB re the largest line, and the level of a line above its neighbours."""

from __future__ import annotations

import numpy as np
from scipy.signal import get_window


def spectrum_db(x: np.ndarray, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Hann-window amplitude spectrum in dB re its largest line (the supply fundamental for i_a)."""
    x = np.asarray(x, dtype=float)
    mag = np.abs(np.fft.rfft(x * get_window("hann", x.size)))
    ref = mag.max() if mag.size and mag.max() > 0 else 1.0
    return np.fft.rfftfreq(x.size, 1 / fs_hz), 20 * np.log10(np.maximum(mag / ref, 1e-300))


def line_level_db(f_hz: np.ndarray, db: np.ndarray, f_line_hz: float, *, neighbourhood_hz: float = 5.0,
                  search_bins: int = 2) -> tuple[float, float]:
    """(level, prominence) of the line nearest ``f_line_hz``: its peak within ±``search_bins`` bins in dB, and
    how far that stands above the median of the ±``neighbourhood_hz`` band around it (the line's bins excluded).
    """
    df = f_hz[1] - f_hz[0]
    i = int(np.argmin(np.abs(f_hz - f_line_hz)))
    level = float(np.max(db[max(i - search_bins, 0): i + search_bins + 1]))
    dist = np.abs(f_hz - f_hz[i])
    band = (dist <= neighbourhood_hz) & (dist > (search_bins + 0.5) * df)
    return level, level - float(np.median(db[band]))
