"""The compiled kernels of the window analysis against plain numpy statements of the same quantities."""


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
    np.testing.assert_allclose(kernels.park_modulus(phases), 5.0, rtol=1e-12)


def test_clipped_fraction_counts_rails_not_quantised_peaks():
    t = np.arange(10000) / 10000
    sine = 10.0 * np.sin(2 * np.pi * 50 * t)
    quantised = np.round(sine / (20.0 / 2**12)) * (20.0 / 2**12)
    railed = np.clip(sine, -9.0, 9.0)
    x = np.stack([sine, quantised, railed])
    got = kernels.clipped_fraction(x, kernels.channel_rows(x.T)[1], 50.0, 10000.0)
    assert got[0] == 0.0 and got[1] == 0.0
    assert got[2] == pytest.approx(np.mean(np.abs(sine) >= 9.0), abs=2e-3)
