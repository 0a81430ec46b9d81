"""Orbital perturbations a system may declare: the attracting body's J2 and an atmosphere.

:class:`Atmosphere` is an exponential density model over the altitude h = |r| - R above the orbit's
surface radius R, rho(h) = density exp(-(h - altitude) / scale_height) [kg/m^3], that turns with the
attracting body about its pole (``rotating``, at :data:`EARTH_ROTATION_RATE`) or stands still in the
inertial frame. :class:`Perturbations` holds J2 (dimensionless; the potential per unit mass is
-mu/r + mu J2 R^2 (3 (r.k)^2 / r^2 - 1) / (2 r^3), k the pole) and the atmosphere. Drag areas and
diameters belong to the bodies and tethers (``components.py``); the pole follows from the orbit's
inclination and argument of latitude (``Orbit.pole``). Each ``validate(where)`` raises
``SystemDefinitionError`` naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tethercontrol.system.validation import finite_field, require

EARTH_J2 = 1.08262668e-3  # EGM96 / WGS-84 zonal coefficient
EARTH_ROTATION_RATE = 7.2921159e-5  # rad/s, sidereal


@dataclass(frozen=True)
class Atmosphere:
    """An exponential atmosphere (module docstring).

    Attributes
    ----------
    density : float
        Density at the reference altitude [kg/m^3], positive.
    altitude : float
        The reference altitude above the surface radius [m].
    scale_height : float
        The e-folding height [m], positive.
    rotating : bool
        The air turns with the attracting body about its pole at ``rotation_rate``; False: at rest in
        the inertial frame.
    rotation_rate : float
        [rad/s]; default: the Earth's sidereal rate.
    """

    density: float
    altitude: float
    scale_height: float
    rotating: bool = True
    rotation_rate: float = EARTH_ROTATION_RATE

    def validate(self, where: str) -> None:
        density = finite_field(self.density, f"{where}.density")
        require(density > 0.0, f"{where}.density", f"must be positive (got {density})")
        finite_field(self.altitude, f"{where}.altitude")
        height = finite_field(self.scale_height, f"{where}.scale_height")
        require(height > 0.0, f"{where}.scale_height", f"must be positive (got {height})")
        require(isinstance(self.rotating, bool), f"{where}.rotating", f"must be true or false (got {self.rotating!r})")
        finite_field(self.rotation_rate, f"{where}.rotation_rate")

    def density_at(self, altitude: float) -> float:
        """rho [kg/m^3] at ``altitude`` [m] above the surface radius."""
        return self.density * math.exp(-(altitude - self.altitude) / self.scale_height)

    @property
    def air_rate(self) -> float:
        """The rate the air turns at about the pole [rad/s] (0 when not ``rotating``)."""
        return self.rotation_rate if self.rotating else 0.0


@dataclass(frozen=True)
class Perturbations:
    """What acts on a system beyond the central inverse-square gravity (module docstring).

    Attributes
    ----------
    j2 : float
        The attracting body's J2 (:data:`EARTH_J2` for the Earth); 0: none. Needs a surface radius.
    atmosphere : Atmosphere or None
        The density model the drag of bodies (``drag_area``) and tethers (``diameter``) uses.
    """

    j2: float = 0.0
    atmosphere: Atmosphere | None = None

    def validate(self, where: str = "perturbations") -> None:
        j2 = finite_field(self.j2, f"{where}.j2")
        require(j2 >= 0.0, f"{where}.j2", f"must be >= 0 (got {j2})")
        if self.atmosphere is not None:
            require(isinstance(self.atmosphere, Atmosphere), f"{where}.atmosphere", "must be an Atmosphere")
            self.atmosphere.validate(f"{where}.atmosphere")

    @property
    def any(self) -> bool:
        return self.j2 != 0.0 or self.atmosphere is not None
