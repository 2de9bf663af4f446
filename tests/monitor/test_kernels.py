"""The compiled kernels of the window analysis against plain numpy statements of the same quantities."""

import math

import numpy as np
import pytest

from monitor import kernels
from sim.spectrum import hann_peak

RNG = np.random.default_rng(7)
POWER = RNG.exponential(1e-8, (3, 1001))
DF = 0.5


def skip_mask(lo, hi, skip_hz, width):
    k = np.arange(lo, hi + 1)
    return np.abs(k * DF - skip_hz) >= width if width > 0 else np.ones(k.size, dtype=bool)


@pytest.mark.parametrize("skip", [(0.0, 0.0), (100.0, 12.5)])
def test_band_medians(skip):
    bands = np.array([[20, 800], [0, 40], [990, 1100]])  # the last one runs past the bins: clipped to them
    want = []
    for lo, hi in bands:
        hi = min(hi, POWER.shape[1] - 1)
        values = POWER[:, lo: hi + 1][:, skip_mask(lo, hi, *skip)]
        want.append(np.mean(10 * np.log10(np.median(values, axis=1))))
    got = kernels.band_medians_db(POWER, bands[:, 0].copy(), bands[:, 1].copy(), DF, *skip)
    np.testing.assert_allclose(got, want, atol=1e-12)
    empty = kernels.band_medians_db(POWER, np.array([10, 30]), np.array([12, 20]), DF, 5.5, 10.0)
    assert np.all(np.isnan(empty))  # every bin skipped; hi below lo


def test_line_levels_read_each_rows_peak_with_grandke():
    bins = np.array([100, 500, 998])
    level = kernels.line_levels_db(POWER, bins, 3)
    idx = np.clip(bins[:, None] + np.arange(-3, 4), 0, POWER.shape[1] - 1)
    peaks = idx[np.arange(bins.size), np.argmax(POWER[:, idx], axis=-1)]
    _, amplitude = hann_peak(np.sqrt(POWER), peaks)
    np.testing.assert_allclose(level, (20 * np.log10(amplitude)).mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(kernels.peak_powers(POWER, bins, 3),
                               np.take_along_axis(POWER, peaks, axis=1).mean(axis=0), rtol=1e-14)


def test_entropy_and_flatness():
    lo, hi = 10, 900
    p = POWER[:, lo: hi + 1][:, skip_mask(lo, hi, 200.0, 20.0)]
    q = p / p.sum(axis=1, keepdims=True)
    entropy = np.mean(-np.sum(q * np.log(q), axis=1) / np.log(p.shape[1]))
    flatness = np.mean(10 * (np.mean(np.log10(p), axis=1) - np.log10(p.mean(axis=1))))
    got = kernels.entropy_flatness(POWER, lo, hi, DF, 200.0, 20.0)
    assert got == pytest.approx((entropy, flatness), abs=1e-10)
    assert flatness == pytest.approx(-2.5, abs=0.3)  # white noise: −γ·10/ln 10
    assert kernels.entropy_flatness(np.zeros((1, 50)), 0, 49, 1.0, 0.0, 0.0) == (0.0, -300.0)


def test_incommensurate_line_skips_the_multiples_of_its_bases():
    power = np.full(1001, 1e-10)
    power[200] = 1e-3  # 100 Hz: a multiple of 50 Hz, left out
    power[347] = 1e-6  # 173.5 Hz: kept
    level, prominence = kernels.incommensurate_line(power, 20, 1000, DF, np.array([50.0, 33.0]), 2.0)
    assert level == pytest.approx(-60.0) and prominence == pytest.approx(40.0)
    assert kernels.incommensurate_line(power, 20, 30, DF, np.array([1.0]), 2.0) == (-300.0, 0.0)


def longest_run(mask):
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return np.max(np.diff(edges.reshape(-1, 2), axis=1), initial=0)


def test_channel_rows_copy_the_channels_and_give_their_stats():
    x = RNG.normal(2.0, 3.0, (3, 5000))
    x[1, 7] = x[1].max() + 1.0
    x[1, 8] = x[1, 7]
    rows, st = kernels.channel_rows(x.T, extra_rows=1)  # time first, as windows hold them
    assert rows.shape == (4, 5000) and rows.flags.c_contiguous
    np.testing.assert_array_equal(rows[:3], x)
    np.testing.assert_allclose(st[:, 1], x.mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(st[:, 2], x.std(axis=1), rtol=1e-12)
    assert list(st[:, 0]) == [0, 0, 0] and st[1, 5] == 2 and st[1, 3] == x[1].max() and st[2, 4] == x[2].min()
    x[1, 100] = x[1, 7]  # a third sample at the max, apart: the longest run stays 2
    x[0, 20:25] = x[0].min()
    _, st = kernels.channel_rows(x.T)
    tol = 1e-12 * (x.max(axis=1) - x.min(axis=1))
    for r in range(3):
        assert st[r, 5] == longest_run(x[r] >= x[r].max() - tol[r])
        assert st[r, 6] == longest_run(x[r] <= x[r].min() + tol[r])
    assert (st[1, 5], st[0, 6]) == (2, 5)
    np.testing.assert_array_equal(kernels.channel_rows(np.asfortranarray(x.T))[1], st)  # any memory layout alike
    assert st[2, 5] == 1 and st[2, 6] == 1  # one sample at each extreme: a run of one
    one_rows, one = kernels.channel_rows(x[0])  # one channel, (n,)
    assert one_rows.shape == (1, 5000) and np.array_equal(one, st[:1])
    x[2, 3] = np.nan
    x[0, 4] = np.inf
    _, st = kernels.channel_rows(x.T)
    assert list(st[:, 0]) == [1, 0, 1] and np.isnan(st[[0, 2], 1:]).all() and np.isfinite(st[1]).all()


def test_park_modulus_of_a_balanced_supply_is_its_amplitude():
    t = np.arange(1000) / 1000
    phases = 5.0 * np.cos(2 * np.pi * 50 * t - np.array([[0.0], [2 * np.pi / 3], [-2 * np.pi / 3]]))
    out = np.empty(1000)
    assert kernels.park_modulus(phases, out) is out
    np.testing.assert_allclose(out, 5.0, rtol=1e-12)


def test_clipped_fraction_counts_rails_not_quantised_peaks():
    t = np.arange(10000) / 10000
    sine = 10.0 * np.sin(2 * np.pi * 50 * t)
    quantised = np.round(sine / (20.0 / 2**12)) * (20.0 / 2**12)
    railed = np.clip(sine, -9.0, 9.0)
    x = np.stack([sine, quantised, railed])
    got = kernels.clipped_fraction(x, kernels.channel_rows(x.T)[1], 50.0, 10000.0)
    assert got[0] == 0.0 and got[1] == 0.0
    assert got[2] == pytest.approx(np.mean(np.abs(sine) >= 9.0), abs=2e-3)


def median_reference(values):
    """The median from sorted values: the middle one, or the mean (a + b) / 2 of the middle two (numba's and
    numpy's arithmetic both)."""
    s = np.sort(values)
    half = s.size // 2
    return s[half] if s.size % 2 else (s[half - 1] + s[half]) / 2


def bits(x):
    return np.asarray(x, dtype=float).view(np.int64)


def random_sets(rng, count):
    """Non-negative sets as spectra give them: log-spread, ties, zeros, TINY-level values, lines; 1 … 1600 long."""
    for i in range(count):
        m = [1, 2, 3, 4][i] if i < 4 else int(rng.integers(1, 1600))
        kind = i % 6
        if kind == 0:  # a spectrum's floor relative to the fundamental, with a few lines
            v = rng.exponential(1.0, m) * np.logspace(rng.uniform(-14, -8), rng.uniform(-8, -3), m)
            v[rng.integers(0, m, 3)] = 10 ** rng.uniform(-5, 2, 3)
        elif kind == 1:  # few distinct values: ties, and zeros
            v = rng.choice([0.0, 1e-30, 3e-12, 3e-12 * (1 + 2**-52), 1.0], m)
        elif kind == 2:  # TINY-level and denormal values
            v = rng.exponential(1e-30, m) * rng.choice([1.0, 1e-290], m)
        elif kind == 3:  # all equal
            v = np.full(m, rng.choice([0.0, 1e-30, 2.5]))
        elif kind == 4:  # a narrow cluster beside one huge outlier: bucketed more than once
            v = 1.0 + rng.integers(0, 50, m) * 2**-52
            v[0] = 1e300
        else:
            v = rng.exponential(1.0, m) ** 8
        yield v


def test_median_is_numbas_bit_for_bit():
    rng = np.random.default_rng(11)
    buf = np.empty(1600)
    for v in random_sets(rng, 600):
        want = median_reference(v)
        assert bits(np.median(v)) == bits(want)  # numpy agrees with the sorted reference
        buf[:v.size] = v
        assert bits(kernels._median(buf, v.size)) == bits(want), v
    for v in ([-1.0, 2.0, 0.5, -3.0], [0.0, -0.0, 1.0], [np.inf, 1.0, 2.0], [np.inf, np.inf]):  # np.median's
        buf[:len(v)] = v
        assert bits(kernels._median(buf, len(v))) == bits(np.median(v))
    assert np.isnan(kernels._median(buf, 0))


def level_reference(rows_values):
    """The kernels' arithmetic: the mean of the rows' 10 log10 max(median, TINY), summed in order."""
    total = 0.0
    for v in rows_values:
        total += 10.0 * math.log10(max(median_reference(v), kernels.TINY))
    return total / len(rows_values)


def test_band_medians_bit_for_bit_over_random_bands():
    rng = np.random.default_rng(12)
    n = 5001
    spectra = [rng.exponential(1.0, (3, n)) * np.logspace(-12, -6, n),
               rng.choice([0.0, 1e-30, 1e-12, 1.0], (2, n)),
               np.maximum(rng.exponential(1e-31, (1, n)) - 2e-31, 0.0)]
    for power in spectra:
        power[:, rng.integers(0, n, 20)] = 10 ** rng.uniform(-5, 0, 20)
        lo = rng.integers(-5, n, 40)
        hi = lo + rng.choice([-1, 0, 1, 2, 88, 338, 1500], 40)  # empty, 1- and 2-bin, a window's bands
        for df, skip, skip_width in ((1.0, 0.0, 0.0), (1.0, 50.0, 25.0), (0.5, 1000.7, 40.0)):
            got = kernels.band_medians_db(power, lo, hi, df, skip, skip_width)
            for j, (lo_j, hi_j) in enumerate(zip(lo, hi, strict=True)):
                k = np.arange(max(lo_j, 0), min(hi_j, n - 1) + 1)
                k = k[~(np.abs(k * df - skip) < skip_width)]
                want = level_reference(power[:, k]) if k.size else np.nan
                assert bits(got[j]) == bits(want) or (np.isnan(want) and np.isnan(got[j])), (lo_j, hi_j, skip)


def test_incommensurate_line_bit_for_bit():
    rng = np.random.default_rng(13)
    k_all = np.arange(5001)
    for i in range(60):
        power = rng.exponential(1.0, 5001) * np.logspace(-10, -7, 5001)
        if i % 3 == 1:
            power = rng.choice([0.0, 1e-12, 1.0], 5001)
        fm, f0 = rng.uniform(300.0, 900.0), rng.uniform(45.0, 65.0)
        df = rng.choice([1.0, 0.5, 0.3])
        if i % 4 == 0:  # multiples on bins, and bins exactly half_hz from them
            fm, f0, df = float(rng.integers(300, 900)) * 4, 50.0, 0.5
        bases = np.array([fm, fm / 2, fm / 3, fm / 4, f0])
        if i % 7 == 5:  # degenerate bases: every bin tested
            bases = np.array([fm, np.inf]) if i % 2 else np.array([f0, -30.0])
        half = rng.choice([6.0, 2.0, 0.0, 3 * df, 0.7 * df, fm / 8])
        lo = int(rng.integers(0, 100))
        hi = int(rng.integers(lo, 2000)) if i % 10 else lo + int(rng.integers(0, 2))
        k = k_all[lo: hi + 1]
        f = k * df
        with np.errstate(divide="ignore", invalid="ignore"):
            kept = ~np.any(np.abs(f[:, None] / bases - np.rint(f[:, None] / bases)) * bases <= half, axis=1)
        got = kernels.incommensurate_line(power, lo, hi, df, bases, half)
        if not kept.any():
            assert got == (-300.0, 0.0)
            continue
        level = 10.0 * math.log10(max(power[k[kept]].max(), kernels.TINY))
        want = level, level - 10.0 * math.log10(max(median_reference(power[lo: hi + 1]), kernels.TINY))
        assert bits(got).tolist() == bits(want).tolist(), (i, half)
