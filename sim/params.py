"""Parameters as plain data: frozen dataclasses with SI units in the field names, validated on creation.

Three groups: the motor (:class:`MotorParams`), the gearbox (:class:`GearParams`) and the paper's knobs
(:class:`OperatingPoint`); a :class:`Preset` bundles the first two under a name and a version. Every field
that can be wrong is checked against an allowed range; :class:`ParameterError` names the field, the value
and the range, so a CLI or REST layer can pass the message to the user as is.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, fields
from typing import Literal


class ParameterError(ValueError):
    """A parameter outside its allowed range."""


class SolverFailure(RuntimeError):
    """The integrator stopped before the end (step size underflow, non-finite state); what it made is kept.
    Here beside :class:`ParameterError`, the other error the command line maps to an exit code, so that the face
    can catch it without importing the solver at start-up."""



#: The paper's five knobs: CLI name -> (OperatingPoint field, unit, the paper's range). Here, not in sim.sweep, so
#: that the command line offers them without importing the solver stack (every ``epg`` command builds its parser).
KNOBS: dict[str, tuple[str, str, tuple[float, float]]] = {
    "current": ("current_a", "A", (0.0, 50.0)),
    "voltage": ("voltage_v", "V", (200.0, 500.0)),
    "temperature-rise": ("temperature_rise_c", "°C", (0.0, 100.0)),
    "wear": ("wear_um", "µm", (0.0, 100.0)),
    "damping-ratio": ("damping_ratio", "", (0.02, 0.18)),
}

def _check(obj: object, name: str, lo: float, hi: float, *, lo_open: bool = False) -> None:
    """``obj.name`` within its range (None passes), else a ParameterError naming it; a number given as an int for a
    float field is stored as a float — the compiled solver takes its parameters as arguments, and an int would be
    a new signature for numba to compile (minutes for the solver; ``stiffness_variation=0`` cost 99 s in CI)."""
    value = getattr(obj, name)
    if value is None:
        return
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        left = "(" if lo_open else "["
        raise ParameterError(f"{type(obj).__name__}.{name} = {value!r} is outside the allowed range {left}{lo}, {hi}]")
    if type(value) is int and "float" in obj.__dataclass_fields__[name].type:
        object.__setattr__(obj, name, float(value))


@dataclass(frozen=True)
class MotorParams:
    """Three-phase squirrel-cage induction motor, T-equivalent circuit (per phase, referred to the stator).

    Defaults: the MATLAB/Simscape "10 HP, 400 V, 50 Hz, 1440 rpm" machine as reproduced in LBNL Modelica
    Buildings (IM_10HP_400V_50Hz.mo), docs/model.md §2.2; ``viscous_friction_nms`` is a recalled preset value [U].

    ``saturation`` switches on main-flux saturation (docs/model.md §2.6): ``magnetizing_h`` is then the
    unsaturated (air-gap line) inductance, and the magnetising curve of :mod:`sim.motor` bends it — a published
    curve, scaled to this machine, not a parameter. Off by default: the linear machine.
    """

    stator_resistance_ohm: float = 0.7384
    rotor_resistance_ohm: float = 0.7402
    stator_leakage_h: float = 3.045e-3
    rotor_leakage_h: float = 3.045e-3
    magnetizing_h: float = 0.1241
    rotor_inertia_kgm2: float = 0.0343
    viscous_friction_nms: float = 5e-4
    pole_pairs: int = 2
    supply_frequency_hz: float = 50.0
    rated_voltage_v: float = 380.0
    saturation: bool = False

    def __post_init__(self) -> None:
        for name in ("stator_resistance_ohm", "rotor_resistance_ohm", "stator_leakage_h", "rotor_leakage_h",
                     "magnetizing_h", "rotor_inertia_kgm2"):
            _check(self, name, 0.0, 1e3, lo_open=True)
        _check(self, "viscous_friction_nms", 0.0, 10.0)
        _check(self, "pole_pairs", 1, 16)
        _check(self, "supply_frequency_hz", 1.0, 400.0)
        _check(self, "rated_voltage_v", 1.0, 1e4)
        if not isinstance(self.saturation, bool):
            raise ParameterError(f"MotorParams.saturation = {self.saturation!r} must be true or false")


@dataclass(frozen=True)
class GearParams:
    """Star planetary gear (carrier fixed): motor → shaft → sun → N planets → ring → shaft → load.

    Geometry is standard involute (no profile shift). ``mesh_frequency_ratio`` selects Option B of docs/model.md §4:
    the sun, planet and ring inertias are multiplied by s_I so that the sun–planet mesh frequency at
    ``reference_speed_rpm`` equals ``mesh_frequency_ratio`` times the mesh natural frequency (None: physical
    inertias). Thermal backlash change follows docs/model.md §3.2: gears at the temperature rise, the carrier/housing
    at ``housing_temperature_ratio`` times it; ``ring_thermal_sign`` = +1 keeps the physical sign (ring–planet
    clearance opens with heat), −1 applies it as a reduction as the paper implies.

    Materials and lubricant (docs/model.md §4): steel E, ν; ``oil_viscosity_mpa_s`` is the inlet dynamic viscosity
    at the reference oil temperature (40 mPa·s ≈ ISO VG 46 at 40 °C) and, when the operating point lets the
    oil follow the gear temperature, η = η_0 exp(−β ΔT) with β = ``oil_viscosity_temperature_coefficient_per_k``
    (0.032 /K fits ISO VG 46 mineral oil, 46 cSt at 40 °C and 6.8 cSt at 100 °C; Reynolds' exponential law
    [A]); ``surface_roughness_um`` is the RMS composite roughness. ``bore_radius_ratio`` (r_int / r_f) and
    ``stiffness_smoothing_cycles`` belong to the potential-energy stiffness (:mod:`sim.stiffness`).
    ``wear_coefficient_m2_per_n`` is the Archard coefficient of mild lubricated steel wear, 5e-18 m²/N: the
    order of magnitude Flodin & Andersson (Wear 207, 1997) work with (docs/model.md §3.6, not verified against the
    paper [U]); wear predictions scale with it.
    """

    sun_teeth: int = 28
    planet_teeth: int = 20
    ring_teeth: int = 68
    planets: int = 4
    module_m: float = 2e-3
    pressure_angle_deg: float = 20.0
    face_width_m: float = 0.02
    sun_inertia_kgm2: float = 1.64e-4
    planet_inertia_kgm2: float = 3.53e-5
    ring_inertia_kgm2: float = 3.01e-3
    load_inertia_kgm2: float = 0.5
    motor_shaft_stiffness_nm_per_rad: float = 3.0e4
    load_shaft_stiffness_nm_per_rad: float = 1.0e5
    shaft_damping_ratio: float = 0.02
    sun_planet_stiffness_n_per_m: float = 3.3e8
    ring_planet_stiffness_n_per_m: float = 4.0e8
    planet_bearing_drag_nms: float = 5e-4
    mesh_phasing: Literal["geometric", "in_phase"] = "geometric"
    ring_sun_phase_cycles: float = 0.0
    gear_expansion_per_k: float = 11.5e-6
    housing_expansion_per_k: float = 11.5e-6
    housing_temperature_ratio: float = 0.0
    ring_thermal_sign: int = 1
    length_scale_m: float = 10e-6
    mesh_frequency_ratio: float | None = None
    reference_speed_rpm: float = 1440.0
    sliding_velocity_smoothing_m_per_s: float = 1e-3
    youngs_modulus_pa: float = 206e9
    poisson_ratio: float = 0.3
    oil_viscosity_mpa_s: float = 40.0
    oil_viscosity_temperature_coefficient_per_k: float = 0.032
    surface_roughness_um: float = 0.4
    bore_radius_ratio: float = 0.5
    stiffness_smoothing_cycles: float = 0.01
    wear_coefficient_m2_per_n: float = 5e-18

    def __post_init__(self) -> None:
        _check(self, "sun_teeth", 12, 400)
        _check(self, "planet_teeth", 12, 400)
        _check(self, "planets", 1, 12)
        if self.ring_teeth != self.sun_teeth + 2 * self.planet_teeth:
            raise ParameterError(
                f"GearParams.ring_teeth = {self.ring_teeth} must equal sun_teeth + 2 planet_teeth = "
                f"{self.sun_teeth + 2 * self.planet_teeth} (standard star gear)")
        if (self.sun_teeth + self.ring_teeth) % self.planets:
            raise ParameterError(
                f"GearParams.planets = {self.planets}: (sun_teeth + ring_teeth) = "
                f"{self.sun_teeth + self.ring_teeth} must be divisible by it for equally spaced planets")
        _check(self, "module_m", 1e-4, 0.1, lo_open=True)
        _check(self, "pressure_angle_deg", 10.0, 35.0)
        _check(self, "face_width_m", 1e-4, 1.0, lo_open=True)
        for name in ("sun_inertia_kgm2", "planet_inertia_kgm2", "ring_inertia_kgm2", "load_inertia_kgm2",
                     "motor_shaft_stiffness_nm_per_rad", "load_shaft_stiffness_nm_per_rad",
                     "sun_planet_stiffness_n_per_m", "ring_planet_stiffness_n_per_m", "length_scale_m",
                     "reference_speed_rpm", "sliding_velocity_smoothing_m_per_s"):
            _check(self, name, 0.0, 1e12, lo_open=True)
        _check(self, "shaft_damping_ratio", 0.0, 1.0)
        _check(self, "planet_bearing_drag_nms", 0.0, 10.0)
        if self.mesh_phasing not in ("geometric", "in_phase"):
            raise ParameterError(f"GearParams.mesh_phasing = {self.mesh_phasing!r} must be 'geometric' or 'in_phase'")
        _check(self, "ring_sun_phase_cycles", 0.0, 1.0)
        _check(self, "gear_expansion_per_k", -1e-4, 1e-4)
        _check(self, "housing_expansion_per_k", -1e-4, 1e-4)
        _check(self, "housing_temperature_ratio", 0.0, 2.0)
        if self.ring_thermal_sign not in (-1, 1):
            raise ParameterError(f"GearParams.ring_thermal_sign = {self.ring_thermal_sign!r} must be -1 or +1")
        _check(self, "mesh_frequency_ratio", 0.0, 20.0, lo_open=True)
        _check(self, "youngs_modulus_pa", 1e9, 1e12)
        _check(self, "poisson_ratio", 0.0, 0.5, lo_open=True)
        _check(self, "oil_viscosity_mpa_s", 0.1, 1e5)
        _check(self, "oil_viscosity_temperature_coefficient_per_k", 0.0, 0.2)
        _check(self, "surface_roughness_um", 0.0, 10.0)
        _check(self, "bore_radius_ratio", 0.05, 0.95)
        _check(self, "stiffness_smoothing_cycles", 1e-3, 0.1)
        _check(self, "wear_coefficient_m2_per_n", 0.0, 1e-12)


@dataclass(frozen=True)
class OperatingPoint:
    """The paper's knobs. The load is set by exactly one of three readings (docs/model.md decision 2):

    - ``current_a``: referred rotor current I_2' (the paper's "current"); the load torque it implies is
      resolved at the motor's rated voltage and then held when ``voltage_v`` changes (decision 3);
    - ``stator_current_a``: stator RMS current I_1 (what an ammeter reads), also resolved at rated voltage;
    - ``load_torque_nm``: the steady load torque the motor delivers, in N·m at the motor shaft.

    ``error_amplitude`` is the static transmission-error amplitude in units of the length scale b_c;
    ``half_backlash_um`` is b_0, the paper's "tooth side gap" (decision 5); ``wear_um`` opens each mesh's
    half backlash by the same amount (docs/model.md §3.2) and, with the potential-energy stiffness, thins the teeth.

    Models: ``friction_model`` "constant" uses ``friction_coefficient`` (0 switches friction off), "xu" and
    "benedict_kelley" compute μ per tooth pair (:mod:`sim.mesh`); ``stiffness_model`` "fourier" is
    k_m (1 + ε cos φ) with ε = ``stiffness_variation``, "potential_energy" the tabulated PE stiffness
    (:mod:`sim.stiffness`; ``stiffness_variation`` is then unused).

    Temperature: ``temperature_rise_c`` is the gears' rise and acts on the backlash; with
    ``oil_follows_temperature`` the oil is taken at the same rise and its viscosity falls (GearParams). The
    motor windings have their own knob, ``winding_temperature_rise_c``: the gear temperature says nothing
    about the motor's, so it is separate and 0 by default; both resistances rise by 0.39 %/K (copper; an
    aluminium cage, 0.40 %/K, is within the same figure).
    """

    current_a: float | None = 10.0
    stator_current_a: float | None = None
    load_torque_nm: float | None = None
    voltage_v: float = 380.0
    temperature_rise_c: float = 50.0
    wear_um: float = 10.0
    damping_ratio: float = 0.01
    stiffness_variation: float = 0.3
    error_amplitude: float = 0.2
    friction_coefficient: float = 0.05
    half_backlash_um: float = 10.0
    friction_model: Literal["constant", "xu", "benedict_kelley"] = "constant"
    stiffness_model: Literal["fourier", "potential_energy"] = "fourier"
    winding_temperature_rise_c: float = 0.0
    oil_follows_temperature: bool = False

    def __post_init__(self) -> None:
        given = [n for n in ("current_a", "stator_current_a", "load_torque_nm") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ParameterError(
                "OperatingPoint: give exactly one of current_a, stator_current_a, load_torque_nm "
                f"(got {', '.join(given) or 'none'})")
        _check(self, "current_a", 0.0, 500.0)
        _check(self, "stator_current_a", 0.0, 500.0)
        _check(self, "load_torque_nm", -1e4, 1e4)
        _check(self, "voltage_v", 0.0, 2e4, lo_open=True)
        _check(self, "temperature_rise_c", -100.0, 300.0)
        _check(self, "wear_um", 0.0, 1000.0)
        _check(self, "damping_ratio", 0.0, 2.0)
        _check(self, "stiffness_variation", 0.0, 0.99)
        _check(self, "error_amplitude", 0.0, 100.0)
        _check(self, "friction_coefficient", 0.0, 0.5)
        _check(self, "half_backlash_um", 0.0, 1000.0)
        _check(self, "winding_temperature_rise_c", -100.0, 300.0)
        for name, allowed in (("friction_model", ("constant", "xu", "benedict_kelley")),
                              ("stiffness_model", ("fourier", "potential_energy"))):
            if getattr(self, name) not in allowed:
                raise ParameterError(f"OperatingPoint.{name} = {getattr(self, name)!r} must be one of {allowed}")
        if not isinstance(self.oil_follows_temperature, bool):
            raise ParameterError(
                f"OperatingPoint.oil_follows_temperature = {self.oil_follows_temperature!r} must be true or false")


@dataclass(frozen=True)
class Preset:
    """A named, versioned parameter set for the motor and the gearbox."""

    name: str
    version: str
    description: str
    motor: MotorParams
    gear: GearParams

    def to_dict(self) -> dict:
        return {"name": self.name, "version": self.version, "description": self.description,
                "motor": asdict(self.motor), "gear": asdict(self.gear)}

    @property
    def sha256(self) -> str:
        """Content hash of the parameters (not of the description), stable across runs and platforms.

        An optional mechanism that is off (:data:`OFF_BY_DEFAULT`) is left out of the hash, so that adding one
        keeps the hash, and with it every dataset's point ids, of the presets that do not use it."""
        motor = {k: v for k, v in asdict(self.motor).items() if OFF_BY_DEFAULT.get(k, object()) != v}
        payload = json.dumps({"motor": motor, "gear": asdict(self.gear)}, sort_keys=True)
        return hashlib.sha256(payload.encode()).hexdigest()


#: Motor fields of mechanisms added after the presets' hashes were published, with their "off" value.
OFF_BY_DEFAULT: dict[str, object] = {"saturation": False}


def field_names(cls: type) -> list[str]:
    return [f.name for f in fields(cls)]
