"""monitor.advice and epg advise on an atlas of known layout (tests/monitor/scripted_atlas.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scripted_atlas import write_scripted_atlas

from epg.cli import main
from monitor.advice import OUTSIDE, Readings, advise, runs
from monitor.atlas import Atlas, parse_axes
from sim import motor as mot
from sim.asset import Asset
from sim.params import ParameterError
from sim.presets import get_preset

PAPER = get_preset("paper")
ASSET = Asset.from_preset(PAPER)


@pytest.fixture(scope="module")
def atlas_path(tmp_path_factory):
    return write_scripted_atlas(tmp_path_factory.mktemp("atlas") / "atlas.parquet")


@pytest.fixture(scope="module")
def atlas(atlas_path):
    return Atlas.load(atlas_path)


def test_grid_point_gives_its_label_the_window_and_the_boundaries(atlas):
    a = advise(atlas, ASSET, Readings(voltage_v=380, temperature_rise_c=50, wear_um=0, current_a=30.0))
    assert a.status == "ok" and a.regime == "periodic-1" and not a.expected["boundary"]
    assert a.window["current"]["periodic_current_a"] == [[15.0, 45.0]]
    stator = a.window["current"]["periodic_stator_current_a"][0]
    assert stator == [round(mot.stator_current_for_knob(PAPER.motor, v, 380.0), 3) for v in (15.0, 45.0)]
    b = a.boundaries
    assert b["current"]["below"] == {"at": 15.0, "regime": "chaotic", "distance": 15.0}
    assert b["current"]["above"]["at"] == 45.0 and b["temperature-rise"]["above"]["at"] == 75.0
    assert b["wear"] == {"below": None, "above": {"at": 30.0, "regime": "chaotic", "distance": 30.0}}
    assert b["voltage"] == {"below": None, "above": None}
    assert a.window["voltage"]["periodic_voltage_v"] == [[300.0, 460.0]]


def test_between_grid_points_the_nearest_decides_and_a_boundary_is_said(atlas):
    a = advise(atlas, ASSET, Readings(voltage_v=380, temperature_rise_c=50, wear_um=0, current_a=16.0))
    assert a.regime == "periodic-1" and a.expected["boundary"] and a.expected["cell"] == ["chaotic", "periodic-1"]
    a = advise(atlas, ASSET, Readings(voltage_v=380, temperature_rise_c=50, wear_um=0, current_a=14.0))
    assert a.regime == "chaotic" and a.expected["boundary"]


def test_an_undecided_grid_point_does_not_stand_for_its_cell_and_a_tie_is_the_less_stable_class(atlas):
    """The scripted atlas is undecided at no load, chaotic at 10 A, periodic from 20 A (at 50 °C, new flanks)."""
    at = {"voltage_v": 380, "temperature_rise_c": 50, "wear_um": 0}
    a = advise(atlas, ASSET, Readings(**at, current_a=3.0))  # nearer the undecided 0 A than the chaotic 10 A
    assert a.regime == "chaotic" and a.expected["boundary"] and a.expected["cell"] == ["chaotic", "uncertain"]
    assert a.expected["nearest_grid_point"]["current"] == 10.0
    assert advise(atlas, ASSET, Readings(**at, current_a=0.0)).regime == "uncertain"  # on the grid point itself
    # a cell with no decided point: undecided (0 A at any voltage, temperature and wear of the cell)
    assert advise(atlas, ASSET, Readings(voltage_v=340, temperature_rise_c=25, wear_um=10, current_a=0.0)).regime \
        == "uncertain"
    for halfway in (15.0, 45.0):  # between chaotic and periodic-1: chaotic, never a promise of periodic
        assert advise(atlas, ASSET, Readings(**at, current_a=halfway)).regime == "chaotic"
    assert runs(np.array([0.0, 5.0, 10.0, 15.0, 20.0]), ["periodic", "uncertain", "periodic", "chaotic",
                                                          "uncertain"]) == [(0.0, 12.5, "periodic"),
                                                                            (12.5, 20.0, "chaotic")]
    assert runs(np.array([0.0, 5.0, 10.0]), ["uncertain", "uncertain", "chaotic"]) == [(0.0, 5.0, "uncertain"),
                                                                                     (5.0, 10.0, "chaotic")]


def test_the_stator_current_reaches_the_knob_through_the_t_circuit(atlas):
    i1 = mot.stator_current_for_knob(PAPER.motor, 30.0, 420.0)
    a = advise(atlas, ASSET, Readings(voltage_v=420, temperature_rise_c=50, wear_um=0,
                                      stator_current_a=(i1 * 0.99, i1, i1 * 1.01)))
    assert a.knobs["current_a"] == pytest.approx(30.0, abs=1e-6) and a.regime == "periodic-1"


@pytest.mark.parametrize("readings, what", [
    (Readings(voltage_v=380, temperature_rise_c=120, wear_um=0, current_a=30.0), "temperature-rise 120"),
    (Readings(voltage_v=200, temperature_rise_c=50, wear_um=0, current_a=30.0), "voltage 200"),
    (Readings(voltage_v=380, temperature_rise_c=50, wear_um=0, stator_current_a=(2.0,)), "not reachable"),
])
def test_outside_the_atlas_there_is_no_regime(atlas, readings, what):
    a = advise(atlas, ASSET, readings)
    assert a.status == "outside" and a.regime is None and not a.window and a.reason.startswith(OUTSIDE)
    assert what in a.reason and a.to_dict()["summary"] == a.reason


def test_bad_readings_and_axes_are_refused():
    with pytest.raises(ParameterError, match="exactly one"):
        Readings(voltage_v=380, temperature_rise_c=50, wear_um=0)
    with pytest.raises(ParameterError, match="one value or three"):
        Readings(voltage_v=380, temperature_rise_c=50, wear_um=0, stator_current_a=(1.0, 2.0))
    with pytest.raises(ParameterError, match="voltage_v"):
        Readings(voltage_v=float("nan"), temperature_rise_c=50, wear_um=0, current_a=3.0)
    assert parse_axes("wear=0..30/4")["wear"] == (0.0, 10.0, 20.0, 30.0)
    with pytest.raises(ParameterError, match="strictly increasing"):
        parse_axes("wear=3:1")


def test_epg_advise(atlas_path, capsys):
    i1 = mot.stator_current_for_knob(PAPER.motor, 30.0, 380.0)
    assert main(["advise", "--stator-current", f"{i1}", "--voltage", "380", "--temperature-rise", "50", "--wear",
                 "0", "--atlas", str(atlas_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["expected"]["regime"] == "periodic-1" and out["window"]["current"]["periodic_current_a"] == [[15, 45]]
    assert main(["advise", "--current", "30", "--temperature-rise", "50", "--wear", "0", "--atlas",
                 str(atlas_path)]) == 0
    text = capsys.readouterr().out
    assert "expected regime: periodic-1" in text and "I2' 15–45 A (stator" in text
    assert main(["advise", "--current", "30", "--temperature-rise", "50", "--wear", "0", "--preset", "steel",
                 "--atlas", str(atlas_path)]) == 2
    assert "rerun epg atlas" in capsys.readouterr().err
