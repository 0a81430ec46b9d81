"""System parameters as data: the numbers of a system, named by their system-file paths, and its
structure, the part that decides the generated code.

Every number of a system file enters the model's CasADi Functions as one parameter vector p, in the
order of :func:`parameter_table`, named by its path (1-based, as in error messages):
``bodies[3].mass`` (finite masses only: a held body, ``inf``, is structure), ``tethers[2].length``,
``tethers[2].density``, ``tethers[2].axial_stiffness``, ``tethers[2].profile.final_length`` (and the
profile's other numbers), ``orbit.radius`` or ``orbit.semi_major_axis`` / ``orbit.eccentricity`` /
``orbit.true_anomaly``, ``orbit.mu``, ``structural_damping_ratio``. Indices refer to the system as
built, i.e. after any ``segments`` splitting (docs/conventions.md).

:class:`Structure` holds everything else: body and tether counts, mode counts, held body,
length-control kinds, alpha of Eq. (1), crawlers, orbit kind, profile kinds and table sizes. Two systems with
the same structure share every CasADi Function and compiled library; a parameter study changes p only.
:func:`with_parameters` returns a system with some numbers replaced (sweeps, finite differences).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

from tethercontrol.system.components import Tether
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.validation import SystemDefinitionError

_PATH = re.compile(r"^(bodies|tethers)\[(\d+)\]\.(.+)$")


@dataclass(frozen=True)
class TetherStructure:
    """What decides one tether's code: mode counts, length control, alpha of Eq. (1) (1 when the
    lower body pays it out, 0 the upper; any real) and the profile's kind and number of parameters."""

    longitudinal: int
    in_plane: int
    out_of_plane: int
    length_control: str
    alpha: float
    profile_kind: str | None
    profile_size: int

    @property
    def n_coordinates(self) -> int:
        return 2 + (self.length_control == "tension") + self.longitudinal + self.in_plane + self.out_of_plane


@dataclass(frozen=True)
class Structure:
    """The structure of a system (hashable): see the module docstring."""

    n_bodies: int
    held_body: int | None  # 1-based index of the body held at the centre of mass, or None
    tethers: tuple[TetherStructure, ...]
    circular: bool
    crawlers: tuple[tuple[int, bool], ...] = ()  # (1-based body, driven) of every crawler

    @property
    def driven_crawlers(self) -> tuple[int, ...]:
        return tuple(body for body, driven in self.crawlers if driven)

    @property
    def n_tethers(self) -> int:
        return len(self.tethers)


def structure_of(system: TetheredSystem) -> Structure:
    """The structure of ``system``."""
    tethers = tuple(
        TetherStructure(
            t.modes.longitudinal,
            t.modes.in_plane,
            t.modes.out_of_plane,
            t.length_control,
            t.reel_alpha,
            None if t.profile is None else t.profile.kind,
            0 if t.profile is None else len(t.profile.parameter_names()),
        )
        for t in system.tethers
    )
    crawlers = tuple((c.body, c.driven) for c in system.crawlers)
    return Structure(system.n_bodies, system.infinite_body, tethers, system.orbit.is_circular, crawlers)


def _orbit_fields(system: TetheredSystem) -> tuple[str, ...]:
    if system.orbit.is_circular:
        return ("radius", "true_anomaly", "mu")
    return ("semi_major_axis", "eccentricity", "true_anomaly", "mu")


def _orbit_keys(orbit, values: dict[str, float]) -> dict[str, float]:
    """``values`` by the orbit's own field names: a circular orbit written with semi_major_axis takes
    its ``orbit.radius`` parameter there."""
    if "radius" in values and orbit.radius is None:
        values = dict(values)
        values["semi_major_axis"] = values.pop("radius")
    return values


def parameter_table(system: TetheredSystem) -> list[tuple[str, float]]:
    """Every parameter of a system with its value.

    Parameters
    ----------
    system
        The system.

    Returns
    -------
    list of (str, float)
        (name, value [SI]) in the order of the model's parameter vector p: finite body masses, then
        per tether its length, density, axial stiffness and profile numbers, the orbit's numbers and
        the structural damping ratio.
    """
    table: list[tuple[str, float]] = []
    for i, body in enumerate(system.bodies, start=1):
        if math.isfinite(body.mass):
            table.append((f"bodies[{i}].mass", float(body.mass)))
    for j, tether in enumerate(system.tethers, start=1):
        where = f"tethers[{j}]"
        table += [
            (f"{where}.length", float(tether.length)),
            (f"{where}.density", float(tether.density)),
            (f"{where}.axial_stiffness", float(tether.axial_stiffness)),
        ]
        if tether.profile is not None:
            names = tether.profile.parameter_names()
            values = tether.profile.parameter_values()
            table += [(f"{where}.profile.{n}", float(v)) for n, v in zip(names, values, strict=True)]
    orbit = system.orbit
    for name in _orbit_fields(system):  # a circular orbit's radius may be written as semi_major_axis, e = 0
        table.append((f"orbit.{name}", orbit.a if name == "radius" else float(getattr(orbit, name))))
    table.append(("structural_damping_ratio", float(system.structural_damping_ratio)))
    return table


def parameter_names(system: TetheredSystem) -> tuple[str, ...]:
    """The names of :func:`parameter_table`, in the order of p."""
    return tuple(name for name, _ in parameter_table(system))


class ParameterIndex:
    """Positions of the named parameters in p, for the model builder (which sees no values)."""

    def __init__(self, names: tuple[str, ...]):
        self.names = names
        self._index = {name: k for k, name in enumerate(names)}

    def __len__(self) -> int:
        return len(self.names)

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def __getitem__(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}; known: {', '.join(self.names)}") from None


def with_parameters(system: TetheredSystem, values: Mapping[str, float]) -> TetheredSystem:
    """A system with some of its numbers replaced (sweeps, finite differences).

    Parameters
    ----------
    system
        The system.
    values
        Parameter name -> new value [SI], e.g. ``{"bodies[3].mass": 6000.0, "orbit.radius": 6.9e6}``
        (names as in :func:`parameter_table`).

    Returns
    -------
    TetheredSystem
        The same structure with the new numbers, validated like a system file; its model shares
        every CasADi Function and compiled library with the original's.

    Raises
    ------
    SystemDefinitionError
        An unknown name, a bad value, or a change of structure (a held body's mass cannot be set,
        a finite mass cannot become ``inf``); the message names the parameter.
    """
    known = set(parameter_names(system))
    bodies, tethers = list(system.bodies), list(system.tethers)
    orbit, top = {}, {}
    for name, value in values.items():
        if name not in known:
            raise SystemDefinitionError(name, f"not a parameter of this system (parameters: {', '.join(sorted(known))})")
        number = float(value)
        match = _PATH.match(name)
        if match:
            group, index, field = match.group(1), int(match.group(2)) - 1, match.group(3)
            if group == "bodies":
                if not math.isfinite(number):
                    raise SystemDefinitionError(name, f"must be finite to keep the structure (got {number})")
                bodies[index] = dataclasses.replace(bodies[index], mass=number)
            else:
                tethers[index] = _tether_with(tethers[index], field, number, name)
        elif name.startswith("orbit."):
            orbit[name.removeprefix("orbit.")] = number
        else:
            top[name] = number
    changed = dataclasses.replace(
        system,
        bodies=tuple(bodies),
        tethers=tuple(tethers),
        orbit=dataclasses.replace(system.orbit, **_orbit_keys(system.orbit, orbit)),
        **top,
    )
    if structure_of(changed) != structure_of(system):
        raise SystemDefinitionError(", ".join(values), "changes the structure of the system")
    return changed


def _tether_with(tether: Tether, field: str, value: float, name: str) -> Tether:
    if field.startswith("profile."):
        profile = tether.profile.with_parameter(field.removeprefix("profile."), value)  # type: ignore[union-attr]
        return dataclasses.replace(tether, profile=profile)
    if field not in ("length", "density", "axial_stiffness"):
        raise SystemDefinitionError(name, "not a tether parameter")
    return dataclasses.replace(tether, **{field: value})
