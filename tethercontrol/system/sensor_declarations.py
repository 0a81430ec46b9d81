"""What a system says it measures: :class:`Sensor` declarations (an output's name and the measurement
chain: noise or its spectral density, bias and its random walk, quantization, sample period,
latency) and the names a system offers, checked from its bodies and
tethers alone, without a model (docs/sensors.md).

Names: ``tension_j_lower|upper`` [N], ``reel_length_j`` [m] and ``reel_rate_j`` [m/s] (tether j's
length varies: ``length_control`` other than ``fixed``), ``position_i_x|y|z`` [m],
``relative_i_k_x|y|z`` [m] (body i relative to body k: a relative GPS), ``specific_force_i_x|y|z``
[m/s^2] (an accelerometer on body i), ``los_theta_j`` and ``los_phi_j``
[rad], ``crawler_i`` [m] (the distance crawler body i has travelled); j a tether and i a body of the
system, 1-based, after any segmenting. The outputs
themselves, y = h(x, u, t) and their C and D, are ``tethercontrol.analysis.sensors``'.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tethercontrol import checks
from tethercontrol.errors import InputError
from tethercontrol.system.validation import SystemDefinitionError

if TYPE_CHECKING:
    from tethercontrol.system.definition import TetheredSystem

__all__ = ["UNITS", "Sensor", "available_sensors", "check_sensor_name", "parse_sensor_name"]

_PATTERN = re.compile(
    r"^(tension)_(\d+)_(lower|upper)$|^(reel_length|reel_rate)_(\d+)$|^(position|specific_force)_(\d+)_([xyz])$"
    r"|^(los_theta|los_phi)_(\d+)$|^(crawler)_(\d+)$|^(relative)_(\d+)_(\d+_[xyz])$"
)
BODY_KINDS = ("position", "specific_force", "relative", "crawler")  # numbered by body; the others by tether

UNITS = {
    "tension": "N", "reel_length": "m", "reel_rate": "m/s", "position": "m", "specific_force": "m/s^2",
    "los_theta": "rad", "los_phi": "rad", "crawler": "m", "relative": "m",
}  # fmt: skip
"""The SI unit of each kind of sensor (of its reading, noise and bias)."""


def parse_sensor_name(name: str) -> tuple[str, int, str] | None:
    """A sensor name's parts: (kind, tether or body number, end or axis; "" for the others), e.g.
    ``("tension", 2, "lower")``, ``("position", 3, "x")``, ``("los_phi", 1, "")``, and for a relative
    position the other body and the axis, ``("relative", 3, "1_x")``; None when ``name`` is not of a
    sensor's form."""
    match = _PATTERN.match(name)
    if match is None:
        return None
    groups = [g for g in match.groups() if g is not None]
    return groups[0], int(groups[1]), groups[2] if len(groups) > 2 else ""


@dataclass(frozen=True)
class Sensor:
    """One measurement: the output ``name`` (module docstring) as a sensor reports it.

    Attributes
    ----------
    name : str
        The output measured (``tension_1_lower``, ``reel_length_2``, ``position_3_x``, ``los_phi_1``).
    noise : float
        Standard deviation of its white noise, in the output's unit (N, m, m/s, rad); >= 0. For a
        sampled sensor it is the standard deviation of each sample; for a continuous one the
        intensity is noise^2 [unit^2 s] (the Kalman filter's R).
    bias : float
        A constant offset added to every reading [unit].
    sample_period : float or None
        Time between readings [s]; None: continuous (under a measured controller: every sample;
        otherwise a ratio p / q of its sample time, each sample given the newest reading,
        docs/sensors.md).
    latency : float
        Delay between the physical value and its reading [s]; >= 0 (``lqg``'s continuous filter
        wants 0; the sampled filters take any).
    noise_density : float or None
        The white noise as a spectral density [unit/sqrt(Hz)] instead of ``noise`` (not both): each
        reading's standard deviation is noise_density / sqrt(T), T its time between readings
        (:meth:`deviation`). None: ``noise`` gives it.
    bias_walk : float
        The bias's random walk [unit/sqrt(s)]: between two readings dt apart it changes by
        bias_walk sqrt(dt) N(0, 1), starting from ``bias``; >= 0. A filter estimates the bias of every
        sensor that has one (``tc.controllers.with_estimator``).
    quantization : float
        The reading's resolution [unit]: each reading is rounded to a multiple of it; 0: none.
    """

    name: str
    noise: float = 0.0
    bias: float = 0.0
    sample_period: float | None = None
    latency: float = 0.0
    noise_density: float | None = None
    bias_walk: float = 0.0
    quantization: float = 0.0

    def __post_init__(self):
        if not isinstance(self.name, str) or parse_sensor_name(self.name) is None:
            raise InputError("name", f"must be a sensor name such as 'tension_1_lower' or 'los_phi_1' (got {self.name!r})")
        object.__setattr__(self, "noise", checks.non_negative_number(self.noise, "noise"))
        object.__setattr__(self, "bias", checks.finite_number(self.bias, "bias"))
        if self.sample_period is not None:
            object.__setattr__(self, "sample_period", checks.positive_number(self.sample_period, "sample_period"))
        object.__setattr__(self, "latency", checks.non_negative_number(self.latency, "latency"))
        if self.noise_density is not None:
            object.__setattr__(self, "noise_density", checks.non_negative_number(self.noise_density, "noise_density"))
            if self.noise > 0.0:
                raise InputError("noise_density", f"give noise or noise_density, not both (noise = {self.noise:g})")
        object.__setattr__(self, "bias_walk", checks.non_negative_number(self.bias_walk, "bias_walk"))
        object.__setattr__(self, "quantization", checks.non_negative_number(self.quantization, "quantization"))

    def deviation(self, sample_time: float) -> float:
        """The standard deviation of one reading's white noise [unit]: ``noise``, or
        noise_density / sqrt(T) with T the sensor's ``sample_period`` (unset: ``sample_time`` [s], the
        controller's)."""
        if self.noise_density is None:
            return self.noise
        return self.noise_density / (self.sample_period or sample_time) ** 0.5

    def variance(self, sample_time: float) -> float:
        """What a filter takes as one reading's error variance [unit^2]: :meth:`deviation` squared plus
        the quantization's q^2 / 12 (a rounding error uniform over one step)."""
        return self.deviation(sample_time) ** 2 + self.quantization**2 / 12.0

    @property
    def unit(self) -> str:
        """The SI unit of its reading, noise and bias (``N``, ``m``, ``m/s``, ``rad``)."""
        return UNITS[parse_sensor_name(self.name)[0]]  # type: ignore[index]


def available_sensors(system: TetheredSystem) -> tuple[str, ...]:
    """Every sensor name the system offers (module docstring), tethers then bodies.

    Parameters
    ----------
    system
        The system.

    Returns
    -------
    tuple of str
        ``tension_j_lower``, ``tension_j_upper``, (``reel_length_j``, ``reel_rate_j``), ``los_theta_j``,
        ``los_phi_j`` per tether, then ``position_i_x|y|z`` per body, ``specific_force_i_x|y|z`` per
        body, ``relative_i_k_x|y|z`` per ordered pair of bodies and ``crawler_i`` per crawler.
    """
    names = []
    for j, tether in enumerate(system.tethers, start=1):
        names += [f"tension_{j}_lower", f"tension_{j}_upper"]
        if tether.varies_in_length:
            names += [f"reel_length_{j}", f"reel_rate_{j}"]
        names += [f"los_theta_{j}", f"los_phi_{j}"]
    bodies = range(1, system.n_bodies + 1)
    names += [f"{kind}_{i}_{axis}" for kind in BODY_KINDS[:2] for i in bodies for axis in "xyz"]
    names += [f"relative_{i}_{k}_{axis}" for i in bodies for k in bodies if k != i for axis in "xyz"]
    names += [f"crawler_{crawler.body}" for crawler in system.crawlers]
    return tuple(names)


def check_sensor_name(name: object, system: TetheredSystem, field: str) -> str:
    """``name`` when the system offers it (:func:`available_sensors`); else a SystemDefinitionError
    naming ``field`` and why: not a sensor's form (the available names listed), a tether or body the
    system does not have, or a reel sensor on a tether of fixed length."""
    parsed = parse_sensor_name(name) if isinstance(name, str) else None
    if parsed is not None:
        kind, number, rest = parsed
        body = kind in BODY_KINDS
        count = system.n_bodies if body else system.n_tethers
        other = int(rest.split("_")[0]) if kind == "relative" else number
        if kind == "relative" and other == number:
            raise SystemDefinitionError(field, f"unknown sensor {name!r}: a body's position relative to another body")
        for index in sorted({number, other}):
            if not 1 <= index <= count:
                what = ("body", "bodies") if body else ("tether", "tethers")
                raise SystemDefinitionError(
                    field, f"unknown sensor {name!r}: the system has no {what[0]} {index} ({what[1]} 1..{count})"
                )
        if kind.startswith("reel") and not system.tethers[number - 1].varies_in_length:
            raise SystemDefinitionError(
                field, f"unknown sensor {name!r}: tether {number} has a fixed length (length_control = 'fixed'), no reel"
            )
    available = available_sensors(system)
    if name not in available:
        raise SystemDefinitionError(field, f"unknown sensor {name!r} (available: {', '.join(available)})")
    return name  # type: ignore[return-value]
