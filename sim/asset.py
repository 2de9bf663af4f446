"""What a plant knows of a machine: the motor's T-circuit/nameplate data and the star gear's tooth counts.

Data only, with one dict form (what ``dataset.json``, a model card and a REST body carry), shared by the
simulator's datasets and the monitor's windows.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from sim.params import MotorParams, Preset


@dataclass(frozen=True)
class Asset:
    """Motor T-circuit/nameplate data (pole pairs, rated voltage, nominal supply frequency) and the star gear's
    tooth counts. Carrier fixed, sun on the motor shaft: the mesh frequency is ``sun_teeth`` × shaft speed."""

    motor: MotorParams
    sun_teeth: int
    planet_teeth: int
    ring_teeth: int
    planets: int

    def __post_init__(self) -> None:
        if not isinstance(self.motor, MotorParams):
            raise ValueError(f"Asset.motor must be a sim.params.MotorParams, got {type(self.motor).__name__}")
        for name in ("sun_teeth", "planet_teeth", "ring_teeth", "planets"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 1:
                raise ValueError(f"Asset.{name} must be a positive integer, got {value!r}")

    @classmethod
    def from_preset(cls, preset: Preset) -> Asset:
        g = preset.gear
        return cls(preset.motor, g.sun_teeth, g.planet_teeth, g.ring_teeth, g.planets)

    @classmethod
    def from_dict(cls, d: dict) -> Asset:
        """The inverse of :meth:`to_dict`."""
        return cls(MotorParams(**d["motor"]), int(d["sun_teeth"]), int(d["planet_teeth"]), int(d["ring_teeth"]),
                   int(d["planets"]))

    def to_dict(self) -> dict:
        """JSON-ready: the tooth counts and ``motor`` as :class:`sim.params.MotorParams`' fields."""
        return asdict(self)

    def mesh_frequency_hz(self, speed_rpm: float) -> float:
        return self.sun_teeth * speed_rpm / 60.0

    @property
    def synchronous_speed_rpm(self) -> float:
        return 60.0 * self.motor.supply_frequency_hz / self.motor.pole_pairs
