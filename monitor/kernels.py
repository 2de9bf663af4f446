"""Compiled loops of the window analysis: band medians, line levels, spectral shape, channel statistics.

Serving classifies one window at a time, and there numpy's per-call cost dominates: the features made ~300
numpy calls on (3, 5001) arrays, ~8 ms a window on this machine, against a budget of 3 ms for features and
prediction. Each kernel here is one pass over the bins it needs. The spectra themselves stay scipy FFTs.

Arrays are channels first (phases as rows); a level averages the rows' levels in dB (``monitor.analysis``).
Cached on disk, keyed on this module's and sim's sources (:func:`sim.jit.jit`): they call
:func:`sim.spectrum.grandke`.
"""

from __future__ import annotations

import math

import numpy as np

from sim.jit import jit
from sim.spectrum import grandke

#: Relative power floor, so that logarithms of an empty spectrum stay finite (−300 dB).
TINY = 1e-30


def _kernel(f=None, **options):
    """:func:`sim.jit.jit` keyed on this module's source too (each kernel captures itself) and on grandke's."""

    def wrap(g):
        return jit(g, captured=(g, grandke), **options)

    return wrap(f) if f is not None else wrap


@_kernel
def _skipped(k: int, df_hz: float, skip_hz: float, skip_width_hz: float) -> bool:
    """Is bin k within ``skip_width_hz`` of ``skip_hz`` (the fundamental's leakage, left out of floors)?"""
    return abs(k * df_hz - skip_hz) < skip_width_hz


@_kernel
def _peak_bin(row: np.ndarray, centre: int, half: int) -> int:
    """The bin of the largest value within ±half bins of ``centre`` (the first of equals): a line's peak,
    wherever the speed estimate put it."""
    best, k = -np.inf, centre
    for i in range(max(centre - half, 0), min(centre + half, row.size - 1) + 1):
        if row[i] > best:
            best, k = row[i], i
    return k


#: The bit pattern of +inf: a larger one, read as an integer, is a NaN.
_INF_BITS = 0x7FF0000000000000

#: Sets this small are insertion-sorted rather than bucketed again.
_SMALL = 16


@_kernel
def _median(buf: np.ndarray, m: int) -> float:
    """numba's ``np.median(buf[:m])``, bit for bit (NaN for m = 0, the mean (a + b) / 2 of the middle two for an
    even m), reordering buf[:m]. Non-negative floats order like their bit patterns as integers, and equal ones
    have equal bits, so a radix selection is exact: bucket the bits over the set's range into ~m/2 buckets, keep
    the bucket holding the middle rank — a band's ~1500 bins narrow to ~10 in one pass, where quickselect makes
    several over a copy. A set with a sign bit (a negative value, −0.0) or a NaN doesn't order so: np.median."""
    if m == 0:
        return math.nan
    keys = buf[:m].view(np.int64)
    lo_key, hi_key, signs = keys[0], keys[0], 0
    for i in range(m):  # indexed, not iterated: this loop vectorises
        lo_key, hi_key, signs = min(lo_key, keys[i]), max(hi_key, keys[i]), signs | keys[i]
    if signs < 0 or hi_key > _INF_BITS:
        return np.median(buf[:m])
    rank, n = (m - 1) // 2, m  # the lower middle rank, within keys[:n]
    pair = m % 2 == 0  # is rank + 1 wanted too, and still within keys[:n]?
    upper = 0.0  # else rank + 1's value, found above keys[:n]
    counts = np.empty(1024, np.int32)
    while n > _SMALL and lo_key < hi_key:
        buckets = 16
        while 2 * buckets < n and buckets < counts.size:
            buckets *= 2
        shift = 0
        while (hi_key - lo_key) >> shift >= buckets:
            shift += 1
        counts[:buckets] = 0
        for i in range(n):  # unsigned, so the index needs no wraparound check
            counts[np.uint64(keys[i] - lo_key) >> np.uint64(shift)] += 1
        b, below = 0, 0
        while below + counts[b] <= rank:
            below += counts[b]
            b += 1
        rank -= below
        edge, width = lo_key + (b << shift), np.uint64(1 << shift)  # bucket b holds edge … edge + width − 1
        if pair and rank + 1 == counts[b]:  # rank + 1 is the least key above bucket b
            least = hi_key
            for i in range(n):
                if keys[i] - edge >= 1 << shift and keys[i] <= least:
                    least, upper = keys[i], buf[i]
            pair = False
        kept, lo_key, hi_key = 0, hi_key, lo_key
        for i in range(n):
            key = keys[i]
            if np.uint64(key - edge) < width:  # keys below edge wrap to large
                keys[kept] = key
                kept += 1
                lo_key, hi_key = min(lo_key, key), max(hi_key, key)
        n = kept
    for i in range(1, n):  # insertion sort; all equal keys (lo_key == hi_key) are sorted already
        key, j = keys[i], i - 1
        while j >= 0 and keys[j] > key:
            keys[j + 1] = keys[j]
            j -= 1
        keys[j + 1] = key
    if m % 2:
        return buf[rank]
    return (buf[rank] + (buf[rank + 1] if pair else upper)) / 2


@_kernel
def band_medians_db(power: np.ndarray, lo: np.ndarray, hi: np.ndarray, df_hz: float, skip_hz: float,
                    skip_width_hz: float) -> np.ndarray:
    """Per band j, the mean over rows of 10 log10 of the median of bins lo[j] … hi[j], less those within
    ``skip_width_hz`` of ``skip_hz``; NaN for a band with no bin left. (Several bands in one call: a window's
    floors are read together.) The skipped bins are one run (k df − skip is monotonic in k), found once a band."""
    out = np.empty(lo.size)
    buf = np.empty(max(power.shape[1], 1))
    for j in range(lo.size):
        first, last = max(lo[j], 0), min(hi[j], power.shape[1] - 1)
        cut_lo, cut_hi = last + 1, last  # the bins kept: first … cut_lo − 1 and cut_hi + 1 … last
        for k in range(first, last + 1):
            if _skipped(k, df_hz, skip_hz, skip_width_hz):
                cut_lo, cut_hi = min(cut_lo, k), k
        below = max(cut_lo - first, 0)
        m = below + max(last - cut_hi, 0)
        if m == 0:
            out[j] = math.nan
            continue
        total = 0.0
        for r in range(power.shape[0]):
            buf[:below] = power[r, first: cut_lo]
            buf[below: m] = power[r, cut_hi + 1: last + 1]
            total += 10.0 * math.log10(max(_median(buf, m), TINY))
        out[j] = total / power.shape[0]
    return out


@_kernel
def line_levels_db(power: np.ndarray, bins: np.ndarray, half: int) -> np.ndarray:
    """Per bin, the level (dB) of the line peaking within ±half bins of it in each row, scalloping undone
    (Grandke on the magnitudes), averaged over the rows."""
    n = power.shape[1]
    out = np.zeros(bins.size)
    for j in range(bins.size):
        for r in range(power.shape[0]):
            k = min(max(_peak_bin(power[r], bins[j], half), 1), n - 2)
            _, amplitude = grandke(math.sqrt(power[r, k]), math.sqrt(power[r, k - 1]), math.sqrt(power[r, k + 1]))
            out[j] += 20.0 * math.log10(max(amplitude, 1e-150))
        out[j] /= power.shape[0]
    return out


@_kernel
def peak_powers(power: np.ndarray, bins: np.ndarray, half: int) -> np.ndarray:
    """Per bin, the largest power within ±half bins of it, averaged over the rows (harmonic powers)."""
    out = np.zeros(bins.size)
    for j in range(bins.size):
        for r in range(power.shape[0]):
            out[j] += power[r, _peak_bin(power[r], bins[j], half)]
        out[j] /= power.shape[0]
    return out


@_kernel
def entropy_flatness(power: np.ndarray, lo: int, hi: int, df_hz: float, skip_hz: float,
                     skip_width_hz: float) -> tuple[float, float]:
    """Normalised spectral entropy (1 for white noise, → 0 for one line) and flatness in dB (−2.5 dB for white
    noise: E ln χ²₂ − ln E χ²₂ = −γ) of bins lo … hi less those within ``skip_width_hz`` of ``skip_hz``, per
    row, averaged; (0, −300) when fewer than two bins are left or a row is empty. One logarithm a bin: with
    q = p/P, −Σ q ln q = ln P − Σ p ln p / P, and the flatness wants Σ ln p too."""
    entropy, flatness = 0.0, 0.0
    for r in range(power.shape[0]):
        m, total, p_log_p, log_sum = 0, 0.0, 0.0, 0.0
        for k in range(lo, hi + 1):
            if not _skipped(k, df_hz, skip_hz, skip_width_hz):
                p = max(power[r, k], TINY)
                ln_p = math.log(p)
                m += 1
                total += p
                p_log_p += p * ln_p
                log_sum += ln_p
        if m < 2 or not total > m * TINY:
            return 0.0, -300.0
        entropy += (math.log(total) - p_log_p / total) / math.log(m)
        flatness += 10.0 * (log_sum / m - math.log(total / m)) / math.log(10.0)
    return entropy / power.shape[0], flatness / power.shape[0]


@_kernel
def _near_multiple(f: float, base: float, half_hz: float) -> bool:
    """Is ``f`` within ``half_hz`` of a multiple of ``base``?"""
    return abs(f / base - np.rint(f / base)) * base <= half_hz


@_kernel
def incommensurate_line(power: np.ndarray, lo: int, hi: int, df_hz: float, bases_hz: np.ndarray,
                        half_hz: float) -> tuple[float, float]:
    """(level, prominence over the median of bins lo … hi) in dB of the strongest bin lo … hi further than
    ``half_hz`` from every multiple of each of ``bases_hz``; (−300, 0) when none is. The test (two divisions)
    is made only where it may hold, within ``half_hz`` and a bin of each multiple (about half the bins for the
    five bases of a mesh and the supply, instead of five tests a bin); on every bin for a base whose stretches
    would overlap or a degenerate one."""
    near = np.zeros(max(hi - lo + 1, 0), np.bool_)
    for base in bases_hz:
        spaced = 2.0 * (half_hz + 2.0 * df_hz) < base < math.inf and df_hz > 0.0  # stretches apart: ≤ one a bin
        first, last = 0, 0
        if spaced:
            first, last = math.floor((lo * df_hz - half_hz) / base), math.ceil((hi * df_hz + half_hz) / base)
        for n in range(first, last + 1):
            a, b = lo, hi
            if spaced:  # a bin's margin, far more than the rounding of the test
                a = max(lo, math.floor((n * base - half_hz) / df_hz) - 1)
                b = min(hi, math.ceil((n * base + half_hz) / df_hz) + 1)
            for k in range(a, b + 1):
                if not near[k - lo] and _near_multiple(k * df_hz, base, half_hz):
                    near[k - lo] = True
    best = -1.0
    for k in range(lo, hi + 1):
        if not near[k - lo]:
            best = max(best, power[k])
    if best < 0.0:
        return -300.0, 0.0
    level = 10.0 * math.log10(max(best, TINY))
    band = power[lo: hi + 1].copy()
    return level, level - 10.0 * math.log10(max(_median(band, band.size), TINY))


def channel_rows(x: np.ndarray, extra_rows: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Samples ``x`` (n, k), time first as meters and files give them → (rows, stats).

    ``rows`` (k + extra_rows, n) is C-contiguous, channels first (what the FFTs and the other kernels read), x's
    channels in the first k rows, the extra rows left for the caller to fill (so that one FFT call can take them
    along without another copy). ``stats`` (k, 7) per channel: non-finite samples, mean, standard deviation,
    max, min, and the longest runs of samples at the max and at the min (within 1e-12 of the span), the runs
    being what :func:`clipped_fraction` needs first; a channel with a non-finite sample has NaN for all but its
    count.

    The copy and the extremes are numpy's (vectorised; a compiled loop's running max, or one fused with the
    transposing copy, is several times slower), the rest :func:`_channel_moments`' vectorisable passes."""
    x = np.asarray(x, dtype=float)
    x = x.reshape(x.shape[0], -1)
    rows = np.empty((x.shape[1] + extra_rows, x.shape[0]))
    channels = rows[: x.shape[1]]
    np.copyto(channels, x.T)
    return rows, _channel_moments(channels, channels.max(axis=1), channels.min(axis=1))


@_kernel
def _longest_run(row: np.ndarray, level: float, sign: float) -> int:
    """The longest run of consecutive samples with sign × sample ≥ level."""
    run, longest = 0, 0
    for v in row:
        run = run + 1 if sign * v >= level else 0
        longest = max(longest, run)
    return longest


@_kernel(fastmath={"reassoc", "contract"})
def _channel_moments(x: np.ndarray, hi: np.ndarray, lo: np.ndarray) -> np.ndarray:
    """:func:`channel_rows`' statistics of rows ``x`` given each row's max and min. Reassociated sums (so they
    vectorise: the moments move by rounding only); no finite-math assumption, so the non-finite count is exact."""
    rows, n = x.shape
    out = np.full((rows, 7), np.nan)
    for r in range(rows):
        row = x[r]
        bad = 0
        for i in range(n):
            bad += not np.isfinite(row[i])
        out[r, 0] = bad
        if bad:
            continue
        total = 0.0
        for i in range(n):
            total += row[i]
        mean = total / n
        tol = 1e-12 * (hi[r] - lo[r])
        top, bottom = hi[r] - tol, lo[r] + tol
        ss, at_hi, at_lo = 0.0, 0, 0
        for i in range(n):  # second pass: deviations from the mean (no cancellation), and the extremes' counts
            ss += (row[i] - mean) ** 2
            at_hi += row[i] >= top
            at_lo += row[i] <= bottom
        out[r, 1], out[r, 2], out[r, 3], out[r, 4] = mean, math.sqrt(ss / n), hi[r], lo[r]
        out[r, 5] = _longest_run(row, top, 1.0) if at_hi > 1 else at_hi  # one sample or none: no run to follow
        out[r, 6] = _longest_run(row, -bottom, -1.0) if at_lo > 1 else at_lo
    return out


@_kernel
def park_modulus(x: np.ndarray, out: np.ndarray) -> np.ndarray:
    """|i_α + j i_β| of three phase currents (rows a, b, c), amplitude-invariant (2/3) Clarke transform, into
    ``out`` (n,) (a spare row of the array the FFT reads) and returned."""
    n = x.shape[1]
    for i in range(n):
        alpha = x[0, i] - 0.5 * (x[1, i] + x[2, i])
        beta = (x[1, i] - x[2, i]) * (math.sqrt(3.0) / 2.0)
        out[i] = math.sqrt(alpha * alpha + beta * beta) * (2.0 / 3.0)
    return out


@_kernel
def clipped_fraction(x: np.ndarray, stats: np.ndarray, f0_hz: float, fs_hz: float) -> np.ndarray:
    """Per channel (rows of finite samples, ``stats`` their :func:`channel_rows` statistics), the fraction of samples in
    flat tops: runs at the channel's maximum (or minimum) value longer than a sampled, quantised sinusoid's own
    peak can hold.

    A sinusoid of amplitude A stays within one ADC step q of its peak for 2 √(2q/A)/(2π f0/fs) samples; a rail
    holds it for as long as the signal is beyond it. Runs of more than twice the former (and of 3 or more) count.
    q is read off the data: the smallest nonzero step between consecutive samples near the top (there the
    signal moves slowly, so its steps are the ADC's; ≈ 0 for unquantised data).
    """
    out = np.zeros(x.shape[0])
    n = x.shape[1]
    for r in range(x.shape[0]):
        hi, lo = stats[r, 3], stats[r, 4]
        span = hi - lo
        if not span > 0.0:
            continue
        for sign in (1.0, -1.0):
            if stats[r, 5 if sign > 0 else 6] < 3:  # no run can count: the common case, decided by the stats
                continue
            top = hi if sign > 0 else -lo
            at_top = top - 1e-12 * span
            q = 0.0
            for i in range(1, n):
                if sign * x[r, i] >= top - 0.05 * span and sign * x[r, i - 1] >= top - 0.05 * span:
                    step = abs(x[r, i] - x[r, i - 1])
                    if step > 0.0 and (q == 0.0 or step < q):
                        q = step
            natural = 2.0 * math.sqrt(2.0 * q / (span / 2.0)) / (2.0 * math.pi * f0_hz / fs_hz) + 1.0
            shortest = max(3.0, 2.0 * natural)
            run, held = 0, 0
            for i in range(n + 1):
                if i < n and sign * x[r, i] >= at_top:
                    run += 1
                else:
                    if run >= shortest:
                        held += run
                    run = 0
            out[r] += held / n
    return out
