"""The machine's data: one dict form both ways, the preset's tooth counts, validation naming the field."""

import json

import pytest

from sim.asset import Asset
from sim.params import MotorParams
from sim.presets import get_preset


def test_dict_round_trip_through_json():
    asset = Asset.from_preset(get_preset("steel"))
    assert Asset.from_dict(json.loads(json.dumps(asset.to_dict()))) == asset
    assert asset.to_dict()["motor"]["pole_pairs"] == asset.motor.pole_pairs


def test_from_preset_and_mesh_frequency_is_sun_teeth_times_shaft_speed():
    asset = Asset.from_preset(get_preset("paper"))
    assert (asset.sun_teeth, asset.planet_teeth, asset.ring_teeth, asset.planets) == (28, 20, 68, 4)
    assert asset.synchronous_speed_rpm == 1500.0
    assert asset.mesh_frequency_hz(1440.0) == pytest.approx(28 * 24.0)


def test_validation_names_the_field():
    with pytest.raises(ValueError, match="Asset.sun_teeth must be a positive integer"):
        Asset(MotorParams(), 0, 20, 68, 4)
    with pytest.raises(ValueError, match="Asset.planets must be a positive integer"):
        Asset(MotorParams(), 28, 20, 68, 2.5)
    with pytest.raises(ValueError, match="Asset.motor must be a sim.params.MotorParams"):
        Asset({"pole_pairs": 2}, 28, 20, 68, 4)
    d = Asset.from_preset(get_preset("paper")).to_dict() | {"planets": 0}
    with pytest.raises(ValueError, match="Asset.planets must be a positive integer"):
        Asset.from_dict(d)
