"""Window: the one representation every ingestion path builds, with errors that say what is wrong."""

import numpy as np
import pytest

from monitor.window import Window


def test_window_accepts_three_phases_or_phase_a_and_reports_its_shape(asset):
    w = Window(np.zeros((1000, 3)), np.zeros((1000, 3)), 10000, asset, speed_rpm=1440)
    assert (w.n_samples, w.duration_s, w.phases.shape, w.fs_hz) == (1000, 0.1, (1000, 3), 10000.0)
    one = Window([0.0, 1.0, 0.0, -1.0], None, 4.0, asset)
    assert one.phases.shape == (4, 1) and one.current_a.dtype == float
    column = Window(np.zeros((50, 1)), None, 1e3, asset)
    assert column.current_a.shape == (50,)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"current_a": np.zeros((100, 2))}, r"current_a must have shape \(n,\) or \(n, 3\)"),
    ({"current_a": np.zeros((1, 3))}, r"current_a must have shape"),
    ({"current_a": [["a", "b", "c"]] * 4}, "current_a must be a numeric array"),
    ({"voltage_v": np.zeros((99, 3))}, r"voltage_v must have shape \(100, 3\)"),
    ({"voltage_v": np.zeros(100)}, r"voltage_v must have shape \(100, 3\)"),
    ({"fs_hz": 0.0}, "fs_hz must be a positive finite number"),
    ({"fs_hz": float("inf")}, "fs_hz must be a positive finite number"),
    ({"fs_hz": "10k"}, "fs_hz must be a positive finite number"),
    ({"asset": "paper"}, "asset must be a sim.asset.Asset"),
    ({"speed_rpm": -5.0}, "speed_rpm must be None or a positive finite number"),
])
def test_window_errors_name_the_field(asset, kwargs, message):
    args = {"current_a": np.zeros((100, 3)), "voltage_v": None, "fs_hz": 1e4, "asset": asset} | kwargs
    with pytest.raises(ValueError, match=message):
        Window(**args)

