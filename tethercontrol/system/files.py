"""TOML system files <-> :class:`TetheredSystem` (format: README "System files").

Every problem is reported as one line naming the file and the key, e.g.
``tecs.toml: tethers[2].density: must be >= 0 (got -0.006)``, through :class:`ConfigError`.
Arrays in ``[initial]`` and the names of ``[[sensors]]`` refer to the model's tethers and bodies, i.e.
after any ``segments`` splitting.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

from tethercontrol.errors import InputError
from tethercontrol.system.actuator_declarations import Actuator
from tethercontrol.system.components import DEFAULT_DRAG_COEFFICIENT, Body, Modes, Tether
from tethercontrol.system.definition import InitialConditions, TetheredSystem
from tethercontrol.system.inputs import input_names
from tethercontrol.system.orbit import Orbit
from tethercontrol.system.perturbations import EARTH_ROTATION_RATE, Atmosphere, Perturbations
from tethercontrol.system.profiles import profile_from_mapping
from tethercontrol.system.sensor_declarations import Sensor, check_sensor_name
from tethercontrol.system.validation import SystemDefinitionError, read_text
from tethercontrol.system.variants import segmented

TOP_KEYS = {
    "name",
    "structural_damping_ratio",
    "orbit",
    "bodies",
    "tethers",
    "crawlers",
    "sensors",
    "initial",
    "simulation",
    "truth",
    "perturbations",
    "actuators",
}
CRAWLER_KEYS = {"body", "profile", "driven"}
CRAWLER_SET = ("length_control", "profile", "deployer", "alpha")  # a crawler's tethers follow it
ORBIT_KEYS = {
    "radius", "semi_major_axis", "eccentricity", "true_anomaly", "mu", "surface_radius", "inclination", "argument_of_latitude",
}  # fmt: skip
BODY_KEYS = {"name", "mass", "drag_area", "drag_coefficient"}
TETHER_KEYS = {
    "length", "density", "axial_stiffness", "modes", "segments", "length_control", "profile", "deployer", "alpha",
    "diameter", "drag_coefficient",
}  # fmt: skip
MODE_KEYS = {"longitudinal", "in_plane", "out_of_plane"}
ANGLE_KEYS = ("theta", "phi", "length")
MODAL_KEYS = ("xi", "eta", "nu")
INITIAL_KEYS = {k + suffix for k in ANGLE_KEYS + MODAL_KEYS for suffix in ("", "_dot")}
SIMULATION_KEYS = {"duration"}
TRUTH_KEYS = {"beads"}
PERTURBATION_KEYS = {"j2", "atmosphere"}
ATMOSPHERE_KEYS = {"density", "altitude", "scale_height", "table", "altitudes", "densities", "rotating", "rotation_rate"}
# a [[sensors]] key -> the Sensor field it sets
ACTUATOR_KEYS = {"input", "bandwidth", "rate_limit", "acceleration_limit", "latency", "impulse_bit"}
SENSOR_KEYS = {
    "name": "name", "noise": "noise", "bias": "bias", "sample_time": "sample_period", "latency": "latency",
    "noise_density": "noise_density", "bias_walk": "bias_walk", "quantization": "quantization",
}  # fmt: skip


class ConfigError(SystemDefinitionError):
    """A system file is invalid: ``str(err)`` is ``"<file>: <field>: <reason>"``."""

    def __init__(self, source: str, field_name: str, message: str):
        self.source = source
        super().__init__(field_name, message)
        self.args = (f"{source}: {field_name}: {message}",)

    def __str__(self) -> str:
        return self.args[0]


def _table(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise SystemDefinitionError(where, f"must be a table (got {type(value).__name__})")
    return value


def _check_keys(data: dict, allowed: set[str], where: str) -> None:
    for key in data:
        if key not in allowed:
            prefix = f"{where}." if where else ""
            raise SystemDefinitionError(f"{prefix}{key}", f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _number(data: dict, key: str, where: str, default: Any = None, *, required: bool = False) -> Any:
    if key not in data:
        if required:
            raise SystemDefinitionError(f"{where}.{key}" if where else key, "required")
        return default
    value = data[key]
    if isinstance(value, str) and value.strip().lower() in ("inf", "infinity"):
        return math.inf
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SystemDefinitionError(f"{where}.{key}" if where else key, f"must be a number (got {value!r})")
    return float(value)


def _string(data: dict, key: str, where: str, default: str) -> str:
    value = data.get(key, default)
    if not isinstance(value, str):
        raise SystemDefinitionError(f"{where}.{key}" if where else key, f"must be a string (got {value!r})")
    return value


def _integer(data: dict, key: str, where: str, default: int) -> int:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise SystemDefinitionError(f"{where}.{key}", f"must be an integer (got {value!r})")
    return value


def _array_of_tables(data: dict, key: str) -> list[dict]:
    value = data.get(key)
    if value is None:
        raise SystemDefinitionError(key, f"required (an array of tables [[{key}]])")
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise SystemDefinitionError(key, f"must be an array of tables [[{key}]]")
    return value


def _orbit(data: dict) -> Orbit:
    raw = _table(data.get("orbit"), "orbit") if "orbit" in data else None
    if raw is None:
        raise SystemDefinitionError("orbit", "required (a table with radius, or semi_major_axis + eccentricity)")
    _check_keys(raw, ORBIT_KEYS, "orbit")
    return Orbit(
        radius=_number(raw, "radius", "orbit"),
        semi_major_axis=_number(raw, "semi_major_axis", "orbit"),
        eccentricity=_number(raw, "eccentricity", "orbit", 0.0),
        true_anomaly=_number(raw, "true_anomaly", "orbit", 0.0),
        mu=_number(raw, "mu", "orbit", Orbit().mu),
        surface_radius=_number(raw, "surface_radius", "orbit"),
        inclination=_number(raw, "inclination", "orbit", 0.0),
        argument_of_latitude=_number(raw, "argument_of_latitude", "orbit", 0.0),
    )


def _bodies(data: dict) -> tuple[Body, ...]:
    bodies = []
    for i, raw in enumerate(_array_of_tables(data, "bodies"), start=1):
        where = f"bodies[{i}]"
        _check_keys(raw, BODY_KEYS, where)
        body = Body(
            _number(raw, "mass", where, required=True),
            _string(raw, "name", where, f"body {i}"),
            drag_area=_number(raw, "drag_area", where, 0.0),
            drag_coefficient=_number(raw, "drag_coefficient", where, DEFAULT_DRAG_COEFFICIENT),
        )
        body.validate(where)
        bodies.append(body)
    return tuple(bodies)


def _tether(raw: dict, where: str, base: Path | None) -> tuple[Tether, int]:
    _check_keys(raw, TETHER_KEYS, where)
    modes_raw = _table(raw.get("modes", {}), f"{where}.modes")
    _check_keys(modes_raw, MODE_KEYS, f"{where}.modes")
    modes = Modes(*(_integer(modes_raw, k, f"{where}.modes", 1) for k in ("longitudinal", "in_plane", "out_of_plane")))
    profile = profile_from_mapping(raw["profile"], f"{where}.profile", base) if "profile" in raw else None
    tether = Tether(
        length=_number(raw, "length", where, required=True),
        density=_number(raw, "density", where, required=True),
        axial_stiffness=_number(raw, "axial_stiffness", where, required=True),
        modes=modes,
        length_control=_string(raw, "length_control", where, "fixed"),  # type: ignore[arg-type]
        profile=profile,
        deployer=_string(raw, "deployer", where, "lower"),  # type: ignore[arg-type]
        alpha=_number(raw, "alpha", where, None),
        diameter=_number(raw, "diameter", where, 0.0),
        drag_coefficient=_number(raw, "drag_coefficient", where, DEFAULT_DRAG_COEFFICIENT),
    )
    tether.validate(where)
    segments = _integer(raw, "segments", where, 1)
    if segments < 1:
        raise SystemDefinitionError(f"{where}.segments", f"must be >= 1 (got {segments})")
    return tether, segments


def _initial(raw: dict, system: TetheredSystem) -> InitialConditions:
    _check_keys(raw, INITIAL_KEYS, "initial")
    q: dict[str, float] = {}
    qdot: dict[str, float] = {}
    n = system.n_tethers
    for key, value in raw.items():
        base = key.removesuffix("_dot")
        target = qdot if key.endswith("_dot") else q
        where = f"initial.{key}"
        if not isinstance(value, list) or len(value) != n:
            raise SystemDefinitionError(where, f"must be an array with one entry per tether ({n})")
        for j, entry in enumerate(value, start=1):
            tether = system.tethers[j - 1]
            if base in ANGLE_KEYS:
                if isinstance(entry, bool) or not isinstance(entry, (int, float)):
                    raise SystemDefinitionError(f"{where}[{j}]", f"must be a number (got {entry!r})")
                if base == "length" and not tether.length_is_dof:
                    raise SystemDefinitionError(
                        f"{where}[{j}]", "tether length is not a degree of freedom (length_control != 'tension')"
                    )
                target[f"{base}_{j}"] = float(entry)
                continue
            count = {"xi": tether.modes.longitudinal, "eta": tether.modes.in_plane, "nu": tether.modes.out_of_plane}[base]
            if not isinstance(entry, list) or len(entry) != count:
                raise SystemDefinitionError(f"{where}[{j}]", f"must be an array of {count} modal amplitudes (got {entry!r})")
            for k, amplitude in enumerate(entry, start=1):
                if isinstance(amplitude, bool) or not isinstance(amplitude, (int, float)):
                    raise SystemDefinitionError(f"{where}[{j}][{k}]", f"must be a number (got {amplitude!r})")
                target[f"{base}_{j}_{k}"] = float(amplitude)
    return InitialConditions(q=q, qdot=qdot)


def _crawler(system: TetheredSystem, raw: dict, where: str, raw_tethers: list[dict], base: Path | None) -> TetheredSystem:
    """``system`` with the crawler of a ``[[crawlers]]`` table (body, and profile or driven = true)."""
    from tethercontrol.system.variants import crawling

    _check_keys(raw, CRAWLER_KEYS, where)
    body = _integer(raw, "body", where, 0)
    if not 2 <= body <= system.n_bodies - 1:
        raise SystemDefinitionError(
            f"{where}.body", f"must be a body with a tether below and above it, 2..{system.n_bodies - 1} (got {body})"
        )
    driven = raw.get("driven", False)
    if not isinstance(driven, bool):
        raise SystemDefinitionError(f"{where}.driven", f"must be true or false (got {driven!r})")
    if driven == ("profile" in raw):
        raise SystemDefinitionError(f"{where}.profile", "give a profile of s(t) or driven = true (exactly one)")
    for j in (body - 1, body):
        for key in CRAWLER_SET:
            if key in raw_tethers[j - 1]:
                raise SystemDefinitionError(f"tethers[{j}].{key}", f"set by crawler {body} (its tethers follow it): remove it")
    profile = None if driven else profile_from_mapping(raw["profile"], f"{where}.profile", base, crawler=True)
    if profile is not None and getattr(profile, "final_length", 1.0) == 0.0:
        raise SystemDefinitionError(f"{where}.profile.distance", "must not be 0")
    try:
        return crawling(system, body, profile, driven=driven)
    except SystemDefinitionError as exc:  # a law's own key (duration, ramp, start) is the crawler's
        for j in (body - 1, body):
            prefix = f"tethers[{j}].profile."
            if exc.field.startswith(prefix) and exc.field != prefix + "final_length":
                raise SystemDefinitionError(f"{where}.profile.{exc.field.removeprefix(prefix)}", exc.reason) from None
        raise


def _sensor(raw: dict, where: str, system: TetheredSystem) -> Sensor:
    """The :class:`Sensor` of a ``[[sensors]]`` table (name, and noise, bias, sample_time, latency,
    noise_density, bias_walk, quantization)."""
    _check_keys(raw, set(SENSOR_KEYS), where)
    if "name" not in raw:
        raise SystemDefinitionError(f"{where}.name", "required (a sensor name such as 'tension_1_lower')")
    name = check_sensor_name(raw["name"], system, f"{where}.name")
    try:
        return Sensor(name, **{SENSOR_KEYS[key]: value for key, value in raw.items() if key != "name"})
    except InputError as exc:  # the Sensor's own field -> the file's key
        key = next(key for key, attribute in SENSOR_KEYS.items() if attribute == exc.field)
        raise SystemDefinitionError(f"{where}.{key}", exc.reason) from None


def _actuators(raws: list[dict], system: TetheredSystem) -> tuple[Actuator, ...]:
    """The ``[[actuators]]`` tables (input, bandwidth, and rate_limit, acceleration_limit, latency,
    impulse_bit), each on one of the system's inputs, at most one per input."""
    inputs, actuators = input_names(system), []
    for k, raw in enumerate(raws, start=1):
        where = f"actuators[{k}]"
        _check_keys(raw, ACTUATOR_KEYS, where)
        for key in ("input", "bandwidth"):
            if key not in raw:
                raise SystemDefinitionError(f"{where}.{key}", "required (an input such as 'tension_1' and its bandwidth [rad/s])")
        try:
            actuator = Actuator(**raw)
        except InputError as exc:  # the Actuator's own field -> the file's key
            raise SystemDefinitionError(f"{where}.{exc.field}", exc.reason) from None
        if actuator.input not in inputs:
            raise SystemDefinitionError(
                f"{where}.input", f"{actuator.input!r} is not an input of this system ({', '.join(inputs)})"
            )
        if any(a.input == actuator.input for a in actuators):
            raise SystemDefinitionError(f"{where}.input", f"{actuator.input!r} has an actuator already")
        actuators.append(actuator)
    return tuple(actuators)


def system_from_mapping(data: dict, base: Path | None = None) -> TetheredSystem:
    """Build and validate a system from a parsed TOML document (raises SystemDefinitionError);
    ``base`` is the folder relative file names (profile tables) are read from."""
    _check_keys(data, TOP_KEYS, "")
    orbit = _orbit(data)
    bodies = _bodies(data)
    parsed = [_tether(raw, f"tethers[{j}]", base) for j, raw in enumerate(_array_of_tables(data, "tethers"), start=1)]
    system = TetheredSystem(
        bodies=bodies,
        tethers=tuple(t for t, _ in parsed),
        orbit=orbit,
        name=_string(data, "name", "", "system"),
        structural_damping_ratio=_number(data, "structural_damping_ratio", "", 0.0),
        perturbations=_perturbations(_table(data["perturbations"], "perturbations"), base)
        if "perturbations" in data
        else Perturbations(),
    )
    raw_tethers = _array_of_tables(data, "tethers")
    for k, raw in enumerate(_array_of_tables(data, "crawlers") if "crawlers" in data else [], start=1):
        system = _crawler(system, raw, f"crawlers[{k}]", raw_tethers, base)
    # Split from the last tether down so that earlier tether numbers stay valid.
    for j in range(len(parsed), 0, -1):
        if parsed[j - 1][1] > 1:
            system = segmented(system, j, parsed[j - 1][1])
    if "initial" in data:
        system = system.with_initial(_initial(_table(data["initial"], "initial"), system))
    if "simulation" in data:
        sim = _table(data["simulation"], "simulation")
        _check_keys(sim, SIMULATION_KEYS, "simulation")
        system = replace(system, simulation_duration=_number(sim, "duration", "simulation"))
    if "sensors" in data:
        raw_sensors = _array_of_tables(data, "sensors")
        system = system.with_sensors([_sensor(raw, f"sensors[{k}]", system) for k, raw in enumerate(raw_sensors, start=1)])
    if "truth" in data:
        system = replace(system, truth_beads=_truth_beads(_table(data["truth"], "truth"), system.n_tethers))
    if "actuators" in data:
        system = replace(system, actuators=_actuators(_array_of_tables(data, "actuators"), system))
    return system


def _perturbations(data: dict, base: Path | None) -> Perturbations:
    """``[perturbations]``: ``j2`` and ``[perturbations.atmosphere]``."""
    _check_keys(data, PERTURBATION_KEYS, "perturbations")
    atmosphere = _atmosphere(_table(data["atmosphere"], "perturbations.atmosphere"), base) if "atmosphere" in data else None
    return Perturbations(j2=_number(data, "j2", "perturbations", 0.0), atmosphere=atmosphere)


def _atmosphere(raw: dict, base: Path | None) -> Atmosphere:
    """Exponential (``density``, ``altitude``, ``scale_height``), or a table: ``table`` (a CSV file
    with columns altitude, density; relative to the system file's folder) or inline ``altitudes``
    and ``densities``."""
    where = "perturbations.atmosphere"
    _check_keys(raw, ATMOSPHERE_KEYS, where)
    rotating = raw.get("rotating", True)
    if not isinstance(rotating, bool):
        raise SystemDefinitionError(f"{where}.rotating", f"must be true or false (got {rotating!r})")
    given = {key: _number(raw, key, where) for key in ("density", "altitude", "scale_height")}  # exponential
    given.update(rotating=rotating, rotation_rate=_number(raw, "rotation_rate", where, EARTH_ROTATION_RATE))
    if "table" in raw:
        name = _string(raw, "table", where, "")
        try:
            table = Atmosphere.from_csv((base or Path.cwd()) / name)
        except SystemDefinitionError as exc:
            raise SystemDefinitionError(f"{where}.table", exc.reason) from None
        given.update(altitudes=table.altitudes, densities=table.densities, source=table.source)
    elif "altitudes" in raw or "densities" in raw:
        given.update(altitudes=_numbers(raw, "altitudes", where), densities=_numbers(raw, "densities", where))
    return Atmosphere(**given)  # validated with the system: exponential or a table, not both


def _numbers(data: dict, key: str, where: str) -> tuple[float, ...]:
    value = data.get(key, [])
    if not isinstance(value, list) or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
        raise SystemDefinitionError(f"{where}.{key}", f"must be a list of numbers (got {value!r:.80})")
    return tuple(float(v) for v in value)


def _truth_beads(data: dict, tethers: int) -> tuple[int, ...]:
    """``[truth] beads``: one integer for every tether, or a list of one per tether (after ``segments``)."""
    _check_keys(data, TRUTH_KEYS, "truth")
    value = data.get("beads")
    if value is None:
        raise SystemDefinitionError(
            "truth.beads", "required in [truth]: beads per tether (an integer, or a list of one per tether)"
        )
    return tuple(value) if isinstance(value, list) else (value,) * tethers


def loads_system(text: str, source: str = "<string>", base: Path | None = None) -> TetheredSystem:
    """Parse a system from TOML text (the format of a system file).

    Parameters
    ----------
    text
        The TOML text.
    source
        The name errors give for it (a file name).
    base
        The folder relative paths in the text are read from (a profile table's ``file``).

    Returns
    -------
    TetheredSystem
        The validated system, tethers split where ``segments`` is given.

    Raises
    ------
    ConfigError
        One line ``"<source>: <key>: <reason>"`` for the first problem found.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "toml", f"not valid TOML ({exc})") from None
    try:
        return system_from_mapping(data, base)
    except ConfigError:
        raise
    except SystemDefinitionError as exc:
        raise ConfigError(source, exc.field, exc.reason) from None


def load_system(path: str | Path) -> TetheredSystem:
    """Load a TOML system file (the format: README "System files").

    Parameters
    ----------
    path
        The system file; relative paths inside it are read from its folder.

    Returns
    -------
    TetheredSystem
        The validated system.

    Raises
    ------
    ConfigError
        One line ``"<file>: <key>: <reason>"``: unreadable or non-UTF-8 file, invalid TOML, unknown
        key, wrong type or a value outside its physical limits.
    """
    path = Path(path)
    try:
        text = read_text(path)
    except SystemDefinitionError as exc:
        raise ConfigError(str(path), exc.field, exc.reason) from None
    return loads_system(text, str(path), path.parent)
