"""The Keplerian orbit of the system's centre of mass: circular (``radius``) or elliptic
(``semi_major_axis``, ``eccentricity``, the true anomaly at t = 0), with ``mu`` [m^3/s^2] and the
``surface_radius`` [m] nothing may go below. Its ``inclination`` and ``argument_of_latitude`` place the
attracting body's pole in the orbit's perifocal frame (``pole``), which only the perturbations
(J2, a rotating atmosphere) need.

Physical limits checked here: an orbit slower than light whose gravity-gradient rate mu/r^3 is a
finite, positive (normal) double everywhere on it, and a perigee above the surface (for Earth's mu,
the default, :data:`EARTH_EQUATORIAL_RADIUS`).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

from tethercontrol.system.validation import finite_field, require

MU_EARTH = 3.986004418e14  # m^3/s^2


EARTH_EQUATORIAL_RADIUS = 6378.137e3  # m (WGS-84); an orbit with Earth's mu must stay above it


SPEED_OF_LIGHT = 299_792_458.0  # m/s; a Newtonian orbit must be far slower


def _gravity_gradient(mu: float, radius: float) -> float | None:
    """mu / r^3 [1/s^2], or None where r^3 overflows."""
    try:
        return mu / radius**3
    except (OverflowError, ZeroDivisionError):
        return None


@dataclass(frozen=True)
class Orbit:
    """Keplerian orbit of the system's centre of mass: circular (``radius``) or elliptic
    (``semi_major_axis`` and ``eccentricity``).

    Attributes
    ----------
    radius : float or None
        Radius of a circular orbit [m].
    semi_major_axis : float or None
        Semi-major axis of an elliptic orbit [m] (instead of ``radius``).
    eccentricity : float
        0 for a circular orbit.
    true_anomaly : float
        True anomaly at t = 0 [rad] (0: perigee).
    mu : float
        Gravitational parameter [m^3/s^2]; default: the Earth's.
    surface_radius : float or None
        Radius of the attracting body's surface [m], below which no body or tether point may go
        (``surface.py``); default (None): the Earth's equatorial radius when ``mu`` is the Earth's, no
        surface (0) for any other mu. ``surface`` gives the value in force.
    """

    radius: float | None = None
    semi_major_axis: float | None = None
    eccentricity: float = 0.0
    true_anomaly: float = 0.0
    mu: float = MU_EARTH
    surface_radius: float | None = None
    inclination: float = 0.0
    argument_of_latitude: float = 0.0

    def validate(self, where: str = "orbit") -> None:
        mu = finite_field(self.mu, f"{where}.mu")
        require(mu > 0.0, f"{where}.mu", f"must be positive (got {mu})")
        if self.radius is not None:
            require(
                self.semi_major_axis is None,
                f"{where}.semi_major_axis",
                "give either radius (circular) or semi_major_axis + eccentricity, not both",
            )
            size_key = f"{where}.radius"
            radius = finite_field(self.radius, size_key)
            require(radius > 0.0, size_key, f"must be positive (got {radius})")
            require(self.eccentricity == 0.0, f"{where}.eccentricity", "a circular orbit (radius) has none")
        else:
            require(self.semi_major_axis is not None, f"{where}.radius", "give radius or semi_major_axis")
            size_key = f"{where}.semi_major_axis"
            radius = finite_field(self.semi_major_axis, size_key)
            require(radius > 0.0, size_key, f"must be positive (got {radius})")
        ecc = finite_field(self.eccentricity, f"{where}.eccentricity")
        require(0.0 <= ecc < 0.9, f"{where}.eccentricity", f"must be in [0, 0.9) (got {ecc})")
        finite_field(self.true_anomaly, f"{where}.true_anomaly")
        inclination = finite_field(self.inclination, f"{where}.inclination")
        require(0.0 <= inclination <= math.pi, f"{where}.inclination", f"must be in [0, pi] rad (got {inclination})")
        finite_field(self.argument_of_latitude, f"{where}.argument_of_latitude")
        if self.surface_radius is not None:
            surface = finite_field(self.surface_radius, f"{where}.surface_radius")
            require(surface >= 0.0, f"{where}.surface_radius", f"must be >= 0 (got {surface})")
        perigee = radius * (1.0 - ecc)
        require(
            perigee > self.surface,
            size_key,
            f"{'perigee ' if ecc else ''}radius {perigee:.6g} m is not above the surface ({self.surface_description})",
        )
        speed = math.sqrt(mu / perigee * (1.0 + ecc))  # at perigee (vis-viva)
        require(
            speed < SPEED_OF_LIGHT,
            size_key,
            f"the orbital speed {speed:.3g} m/s (mu = {mu:.6g} m^3/s^2) is not below the speed of light: "
            "Newtonian mechanics does not apply",
        )
        # mu/r^3 sets the orbital rate and the gravity gradient: it must be a finite, normal double
        # from perigee (largest) to apogee (smallest), or the equations overflow or vanish.
        for r in (perigee, radius * (1.0 + ecc)):
            gradient = _gravity_gradient(mu, r)
            require(
                gradient is not None and sys.float_info.min < gradient < math.inf,
                size_key,
                f"mu/r^3 at r = {r:.6g} m (mu = {mu:.6g} m^3/s^2) over- or underflows a double: no usable orbital rate",
            )

    @property
    def a(self) -> float:
        """Semi-major axis [m] (the radius of a circular orbit)."""
        return float(self.radius if self.radius is not None else self.semi_major_axis)  # type: ignore[arg-type]

    @property
    def perigee(self) -> float:
        """Perigee radius a (1 - e) [m] (the radius of a circular orbit)."""
        return self.a * (1.0 - self.eccentricity)

    @property
    def surface(self) -> float:
        """The surface radius in force [m] (``surface_radius``, or its default)."""
        if self.surface_radius is not None:
            return float(self.surface_radius)
        return EARTH_EQUATORIAL_RADIUS if self.mu == MU_EARTH else 0.0

    @property
    def surface_description(self) -> str:
        """The surface in words, for messages: its radius and where it comes from."""
        if self.surface_radius is not None:
            return f"orbit.surface_radius = {self.surface:.7g} m"
        if self.mu == MU_EARTH:
            return f"the Earth's equatorial radius {EARTH_EQUATORIAL_RADIUS:.7g} m, the default for Earth's mu"
        return "none: mu is not the Earth's and orbit.surface_radius is not set"

    @property
    def is_circular(self) -> bool:
        """Eccentricity 0."""
        return self.eccentricity == 0.0

    @property
    def mean_motion(self) -> float:
        """Mean motion n = sqrt(mu/a^3) [rad/s]; the orbital rate Omega_c of a circular orbit."""
        return math.sqrt(self.mu / self.a**3)

    @property
    def pole(self) -> tuple[float, float, float]:
        """The attracting body's pole (unit vector) in the perifocal frame (x towards perigee, z along
        the orbit normal): (sin i sin w, sin i cos w, cos i), w = argument_of_latitude - true_anomaly
        the argument of perigee."""
        w = self.argument_of_latitude - self.true_anomaly
        i = self.inclination
        return (math.sin(i) * math.sin(w), math.sin(i) * math.cos(w), math.cos(i))
