"""Orbital perturbations a system may declare: the attracting body's J2 and an atmosphere.

:class:`Atmosphere` is a density model over the altitude h = |r| - R above the orbit's surface
radius R: exponential, rho(h) = density exp(-(h - altitude) / scale_height) [kg/m^3], or a table,
log-linear between its altitudes (and beyond, each end interval's scale height carried on); it
turns with the attracting body about its pole (``rotating``, at :data:`EARTH_ROTATION_RATE`) or
stands still in the inertial frame. :class:`Perturbations` holds J2 (dimensionless; the potential per unit mass is
-mu/r + mu J2 R^2 (3 (r.k)^2 / r^2 - 1) / (2 r^3), k the pole) and the atmosphere. Drag areas and
diameters belong to the bodies and tethers (``components.py``); the pole follows from the orbit's
inclination and argument of latitude (``Orbit.pole``). Each ``validate(where)`` raises
``SystemDefinitionError`` naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tethercontrol.system.validation import SystemDefinitionError, finite_field, read_csv_columns, require

EARTH_J2 = 1.08262668e-3  # EGM96 / WGS-84 zonal coefficient
EARTH_ROTATION_RATE = 7.2921159e-5  # rad/s, sidereal


@dataclass(frozen=True)
class Atmosphere:
    """The density of the air over the altitude h = |r| - R above the orbit's surface radius R, and
    how it moves (module docstring): exponential (``density``, ``altitude``, ``scale_height``) or a
    table (``altitudes``, ``densities``), log-linear between its points and beyond its ends (each end
    interval's scale height carries on).

    Attributes
    ----------
    density : float or None
        Exponential: the density at the reference altitude [kg/m^3], positive.
    altitude : float or None
        Exponential: the reference altitude above the surface radius [m].
    scale_height : float or None
        Exponential: the e-folding height [m], positive.
    altitudes : tuple of float
        Table: altitudes [m], strictly increasing, at least two.
    densities : tuple of float
        Table: the density at each [kg/m^3], positive.
    source : str
        Where a table was read from (messages only).
    rotating : bool
        The air turns with the attracting body about its pole at ``rotation_rate``; False: at rest in
        the inertial frame.
    rotation_rate : float
        [rad/s]; default: the Earth's sidereal rate.
    """

    density: float | None = None
    altitude: float | None = None
    scale_height: float | None = None
    altitudes: tuple[float, ...] = ()
    densities: tuple[float, ...] = ()
    source: str = ""
    rotating: bool = True
    rotation_rate: float = EARTH_ROTATION_RATE

    def __post_init__(self) -> None:
        object.__setattr__(self, "altitudes", tuple(self.altitudes))
        object.__setattr__(self, "densities", tuple(self.densities))

    @property
    def is_table(self) -> bool:
        return bool(self.altitudes or self.densities)

    def validate(self, where: str) -> None:
        exponential = (self.density, self.altitude, self.scale_height)
        if self.is_table:
            require(
                all(v is None for v in exponential),
                f"{where}.density",
                "give an exponential model (density, altitude, scale_height) or a table, not both",
            )
            self._validate_table(f"{where}.table" if self.source else f"{where}.altitudes")
        else:
            for name, value in zip(("density", "altitude", "scale_height"), exponential, strict=True):
                require(value is not None, f"{where}.{name}", "required (or a table of altitudes and densities)")
            density = finite_field(self.density, f"{where}.density")
            require(density > 0.0, f"{where}.density", f"must be positive (got {density})")
            finite_field(self.altitude, f"{where}.altitude")
            height = finite_field(self.scale_height, f"{where}.scale_height")
            require(height > 0.0, f"{where}.scale_height", f"must be positive (got {height})")
        require(isinstance(self.rotating, bool), f"{where}.rotating", f"must be true or false (got {self.rotating!r})")
        finite_field(self.rotation_rate, f"{where}.rotation_rate")

    def _validate_table(self, where: str) -> None:
        altitudes, densities = self.altitudes, self.densities
        origin = f"{self.source}: " if self.source else ""
        require(len(altitudes) == len(densities), where, f"{origin}{len(altitudes)} altitudes but {len(densities)} densities")
        require(len(altitudes) >= 2, where, f"{origin}needs at least two points (got {len(altitudes)})")
        for k, (h, rho) in enumerate(zip(altitudes, densities, strict=True), start=1):
            require(math.isfinite(h), where, f"{origin}altitude {h!r} at row {k} is not finite")
            require(math.isfinite(rho) and rho > 0.0, where, f"{origin}density {rho!r} at row {k} is not positive and finite")
        for k in range(1, len(altitudes)):
            require(
                altitudes[k] > altitudes[k - 1],
                where,
                f"{origin}altitudes must increase: row {k + 1} ({altitudes[k]:g} m) after {altitudes[k - 1]:g} m",
            )

    def log_table(self) -> tuple[np.ndarray, np.ndarray]:
        """(altitudes [m], ln density [ln(kg/m^3)]) of the log-linear law: the table, or for the
        exponential the two points h_0 and h_0 + H (ln rho falls by 1 over H)."""
        if self.is_table:
            return np.array(self.altitudes, float), np.log(np.array(self.densities, float))
        base = math.log(self.density)  # type: ignore[arg-type]
        return np.array([self.altitude, self.altitude + self.scale_height]), np.array([base, base - 1.0])  # type: ignore[operator]

    def density_at(self, altitude: float | np.ndarray) -> float | np.ndarray:
        """rho [kg/m^3] at ``altitude`` [m] above the surface radius (log-linear, extrapolated beyond
        the ends)."""
        heights, logs = self.log_table()
        h = np.asarray(altitude, float)
        k = np.clip(np.searchsorted(heights, h) - 1, 0, len(heights) - 2)
        slope = (logs[k + 1] - logs[k]) / (heights[k + 1] - heights[k])
        value = np.exp(logs[k] + slope * (h - heights[k]))
        return float(value) if value.ndim == 0 else value

    @classmethod
    def from_csv(cls, path: str | Path, **motion) -> Atmosphere:
        """A table from a CSV file with a header row and columns ``altitude`` [m] and ``density``
        [kg/m^3]; ``motion``: ``rotating``, ``rotation_rate`` (SystemDefinitionError, field ``file``,
        naming the file and the problem)."""
        columns = read_csv_columns(Path(path))
        if "altitude" not in columns or "density" not in columns:
            raise SystemDefinitionError("file", f"{path}: needs columns 'altitude' and 'density' (got {', '.join(columns)})")
        return cls(altitudes=tuple(columns["altitude"]), densities=tuple(columns["density"]), source=str(path), **motion)

    @property
    def lowest_altitude(self) -> float | None:
        """A table's lowest altitude [m] (None for the exponential, which holds everywhere)."""
        return self.altitudes[0] if self.is_table else None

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
