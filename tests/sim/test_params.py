"""Parameter validation and presets."""

from dataclasses import replace

import pytest

from sim.params import GearParams, MotorParams, OperatingPoint, ParameterError
from sim.presets import PRESETS, get_preset


@pytest.mark.parametrize(
    ("cls", "kwargs", "field", "allowed"),
    [
        (OperatingPoint, {"wear_um": -1.0}, "wear_um", "[0.0, 1000.0]"),
        (OperatingPoint, {"damping_ratio": float("nan")}, "damping_ratio", "[0.0, 2.0]"),
        (OperatingPoint, {"voltage_v": 0.0}, "voltage_v", "(0.0, 20000.0]"),
        (OperatingPoint, {"stiffness_variation": 1.5}, "stiffness_variation", "[0.0, 0.99]"),
        (MotorParams, {"stator_resistance_ohm": 0.0}, "stator_resistance_ohm", "(0.0, 1000.0]"),
        (GearParams, {"planets": 0}, "planets", "[1, 12]"),
        (GearParams, {"mesh_frequency_ratio": -1.0}, "mesh_frequency_ratio", "(0.0, 20.0]"),
    ],
)
def test_invalid_parameter_names_field_value_and_range(cls, kwargs, field, allowed):
    with pytest.raises(ParameterError) as err:
        cls(**kwargs)
    msg = str(err.value)
    assert f"{cls.__name__}.{field}" in msg and allowed in msg and repr(next(iter(kwargs.values()))) in msg


def test_exactly_one_load_reading():
    with pytest.raises(ParameterError, match="exactly one of"):
        OperatingPoint(current_a=10.0, load_torque_nm=40.0)
    with pytest.raises(ParameterError, match="got none"):
        OperatingPoint(current_a=None)
    assert OperatingPoint(current_a=None, stator_current_a=12.0).stator_current_a == 12.0


def test_model_selectors_are_checked():
    with pytest.raises(ParameterError, match="friction_model = 'xu2' must be one of"):
        OperatingPoint(friction_model="xu2")
    with pytest.raises(ParameterError, match="stiffness_model = 'fem' must be one of"):
        OperatingPoint(stiffness_model="fem")
    with pytest.raises(ParameterError, match="oil_follows_temperature"):
        OperatingPoint(oil_follows_temperature="yes")
    with pytest.raises(ParameterError, match="GearParams.poisson_ratio"):
        GearParams(poisson_ratio=0.6)


def test_gear_consistency_checks():
    with pytest.raises(ParameterError, match="ring_teeth = 70 must equal"):
        GearParams(sun_teeth=28, planet_teeth=20, ring_teeth=70)
    with pytest.raises(ParameterError, match="divisible"):
        GearParams(planets=5)
    with pytest.raises(ParameterError, match="mesh_phasing"):
        GearParams(mesh_phasing="random")


#: The presets' content hashes as datasets and runs recorded them (paper 0.3, steel 0.2): a change of any
#: parameter must come with a new preset version and a new value here.
PRESET_SHA256 = {"paper": "1149940358a3692f17d5fef2940263ad5c0f568244a6814d68332ba1190fa9c9",
                 "steel": "f829a43e42439097885df4201c2964480e98206fe5cec7ab421922c75dacf7af"}


def test_presets_hash_is_pinned_and_covers_the_parameters_only():
    paper, steel = get_preset("paper"), get_preset("steel")
    assert {name: get_preset(name).sha256 for name in PRESETS} == PRESET_SHA256
    assert (paper.version, steel.version) == ("0.3", "0.2")
    assert replace(paper, name="renamed", description="other words").sha256 == PRESET_SHA256["paper"]
    wetter = replace(paper, gear=replace(paper.gear, oil_viscosity_mpa_s=paper.gear.oil_viscosity_mpa_s * 1.01))
    assert wetter.sha256 != PRESET_SHA256["paper"]
    assert set(PRESETS) == {"paper", "steel"}
    # The in-phase planets of decision 9: Z_s/N and Z_r/N integers.
    g = paper.gear
    assert g.sun_teeth % g.planets == 0 and g.ring_teeth % g.planets == 0
    with pytest.raises(ParameterError, match="unknown preset 'nope'"):
        get_preset("nope")


def test_whole_numbers_for_float_fields_are_stored_as_floats_and_counts_stay_ints():
    """An int where a float belongs would reach the compiled solver as a new numba signature (a compile of
    minutes); tooth and planet counts stay ints; a bool is no number."""
    op = OperatingPoint(current_a=10, stiffness_variation=0, error_amplitude=0, friction_coefficient=0)
    assert all(type(getattr(op, f)) is float for f in ("current_a", "stiffness_variation", "error_amplitude",
                                                         "friction_coefficient", "voltage_v"))
    gear = replace(get_preset("paper").gear, planets=4)
    assert type(gear.planets) is int and type(gear.sun_teeth) is int
    assert type(replace(get_preset("paper").motor, pole_pairs=2).pole_pairs) is int
    with pytest.raises(ParameterError, match="wear_um = True"):
        OperatingPoint(wear_um=True)
