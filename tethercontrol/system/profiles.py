"""Prescribed length laws l(t) for tethers with ``length_control = "prescribed"``.

A profile is written once as a CasADi expression of time and of its own numbers (its parameters,
which enter the model's parameter vector as ``tethers[j].profile.<name>``), so the model
differentiates it exactly (l-dot and l-double-dot enter the equations of motion through automatic
differentiation) and a new profile of the same kind needs no new code. Times in s, lengths in m.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from tethercontrol.system.validation import SystemDefinitionError, finite_field, read_csv_columns, require


class LengthProfile:
    """Interface: the class method ``symbolic(t, initial_length, parameters)`` -> l(t) as a CasADi
    expression of the scalar ``t``, the initial length and the vector of the profile's parameters (in
    the order of ``parameter_names()``; values ``parameter_values()``): the law of a kind of profile,
    whose numbers are all in ``parameters``."""

    kind: str = ""

    def parameter_names(self) -> tuple[str, ...]:
        """The names of the profile's numbers (``tethers[j].profile.<name>`` in the model's p)."""
        raise NotImplementedError

    def parameter_values(self) -> tuple[float, ...]:
        """Their values [s, m, m/s], in the order of :meth:`parameter_names`."""
        raise NotImplementedError

    def with_parameter(self, name: str, value: float) -> LengthProfile:
        """The same kind of profile with parameter ``name`` set to ``value``."""
        raise NotImplementedError

    @classmethod
    def symbolic(cls, t, initial_length, parameters):
        """l(t) [m] as a CasADi expression of the time ``t`` [s], the tether's initial length [m] and
        the profile's parameter vector (symbols or numbers)."""
        raise NotImplementedError

    def expression(self, t, initial_length: float):
        """l(t) with this profile's own numbers."""
        return self.symbolic(t, initial_length, ca.DM(self.parameter_values()))

    def validate(self, where: str, initial_length: float) -> None:
        """Raise SystemDefinitionError naming ``where`` (e.g. ``tethers[2].profile``) when the profile
        cannot drive a tether of ``initial_length`` [m] (non-finite numbers, lengths not positive)."""
        raise NotImplementedError

    def breakpoints(self, initial_length: float) -> tuple[float, ...]:
        """Times [s] where the law is not smooth (the simulator restarts its integrator there)."""
        return ()

    @property
    def max_length(self) -> float:
        """The longest length the profile reaches [m] (a deployer must hold that much tether)."""
        raise NotImplementedError

    def length_range(self, initial_length: float) -> tuple[float, float]:
        """The least and the largest length [m] the law reaches."""
        raise NotImplementedError

    def evaluate(self, t: np.ndarray | float, initial_length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Length [m], rate [m/s] and acceleration [m/s^2] at times ``t`` [s]."""
        ts = ca.SX.sym("t")
        length = self.expression(ts, initial_length)
        rate = ca.jacobian(length, ts)
        accel = ca.jacobian(rate, ts)
        fn = ca.Function("profile", [ts], [length, rate, accel])
        times = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.array([[float(v) for v in fn(tk)] for tk in times])
        return out[:, 0], out[:, 1], out[:, 2]


class _MonotonicLaw(LengthProfile):
    """A law (a frozen dataclass) that moves monotonically from the initial length to ``final_length``
    [m] over ``duration`` [s] from ``start`` [s]; its numbers are its fields but ``kind``, in order."""

    final_length: float
    duration: float
    start: float

    def parameter_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(self) if f.name != "kind")  # type: ignore[arg-type]

    def parameter_values(self) -> tuple[float, ...]:
        return tuple(getattr(self, name) for name in self.parameter_names())

    def with_parameter(self, name: str, value: float) -> _MonotonicLaw:
        return dataclasses.replace(self, **{name: value})  # type: ignore[type-var]

    def validate(self, where: str, initial_length: float) -> None:
        final = finite_field(self.final_length, f"{where}.final_length")
        require(final > 0.0, f"{where}.final_length", f"must be positive (got {final})")
        duration = finite_field(self.duration, f"{where}.duration")
        require(duration > 0.0, f"{where}.duration", f"must be positive (got {duration})")
        start = finite_field(self.start, f"{where}.start")
        require(start >= 0.0, f"{where}.start", f"must be >= 0 (got {start})")
        del initial_length

    @property
    def max_length(self) -> float:
        return float(self.final_length)

    def length_range(self, initial_length: float) -> tuple[float, float]:
        return min(initial_length, self.final_length), max(initial_length, self.final_length)  # monotonic


@dataclass(frozen=True)
class PaperEq32(_MonotonicLaw):
    """The paper's Eq. (32): l = l0 + (dl/T) [tau - T/(2 pi) sin(2 pi tau/T)], tau = t - start in [0, T].

    Rate and acceleration are zero at both ends (the law is C2); l0 is the tether's initial length and
    dl = ``final_length`` - l0. The deployer's mass follows m = m0 - rho (l - l0) (Eq. 32, third line).

    Attributes
    ----------
    final_length : float
        l at the end [m].
    duration : float
        T [s].
    start : float
        When the deployment begins [s]; l = l0 before.
    """

    final_length: float
    duration: float
    start: float = 0.0
    kind: str = "paper-eq32"

    @classmethod
    def symbolic(cls, t, initial_length, parameters):
        final_length, period, start = parameters[0], parameters[1], parameters[2]
        tau = ca.fmin(ca.fmax(t - start, 0.0), period)
        delta = final_length - initial_length
        return initial_length + delta / period * (tau - period / (2.0 * math.pi) * ca.sin(2.0 * math.pi * tau / period))

    def breakpoints(self, initial_length: float) -> tuple[float, ...]:
        return (self.start, self.start + self.duration)

    def peak_rate(self, initial_length: float) -> float:
        """Largest |l-dot| [m/s] = 2 |dl| / T, reached at mid-deployment."""
        return 2.0 * abs(self.final_length - initial_length) / self.duration


@dataclass(frozen=True)
class ConstantSpeed(_MonotonicLaw):
    """Constant speed with smooth start and stop: the rate rises as a half cosine over ``ramp``
    seconds, holds V = dl / (T - ramp), and falls back over the last ``ramp`` seconds, so that l is C2
    (rate and acceleration zero at both ends) and the peak rate, V, is the least of any law with
    such ramps. With ramp = T/2 it is Eq. (32)'s rate law.

    Written as l = l0 + V [h(tau) - h(tau - (T - ramp))], tau = t - start in [0, T], with
    h(x) = (x_c - ramp/pi sin(pi x_c / ramp)) / 2 + max(x - ramp, 0), x_c = x clipped to [0, ramp].

    Attributes
    ----------
    final_length : float
        l at the end [m].
    duration : float
        T [s].
    ramp : float
        Length of the start and of the stop [s], 0 < ramp <= T/2.
    start : float
        When the motion begins [s]; l = l0 before.
    """

    final_length: float
    duration: float
    ramp: float
    start: float = 0.0
    kind: str = "constant-speed"

    @classmethod
    def symbolic(cls, t, initial_length, parameters):
        final_length, period, ramp, start = (parameters[k] for k in range(4))

        def ramped(x):
            inside = ca.fmin(ca.fmax(x, 0.0), ramp)
            return 0.5 * (inside - ramp / math.pi * ca.sin(math.pi * inside / ramp)) + ca.fmax(x - ramp, 0.0)

        tau = ca.fmin(ca.fmax(t - start, 0.0), period)
        speed = (final_length - initial_length) / (period - ramp)
        return initial_length + speed * (ramped(tau) - ramped(tau - (period - ramp)))

    def validate(self, where: str, initial_length: float) -> None:
        super().validate(where, initial_length)
        ramp = finite_field(self.ramp, f"{where}.ramp")
        require(0.0 < ramp <= 0.5 * self.duration, f"{where}.ramp", f"must be in (0, duration/2] (got {ramp})")

    def breakpoints(self, initial_length: float) -> tuple[float, ...]:
        begin, end = self.start, self.start + self.duration
        return (begin, begin + self.ramp, end - self.ramp, end)

    def peak_rate(self, initial_length: float) -> float:
        """Largest |l-dot| [m/s] = |dl| / (T - ramp), held between the ramps."""
        return abs(self.final_length - initial_length) / (self.duration - self.ramp)


@dataclass(frozen=True)
class TabulatedProfile(LengthProfile):
    """A length table l(t_k) replayed as a C2 cubic spline (scipy ``CubicSpline``, not-a-knot), or,
    when the table also gives the rates l'(t_k) [m/s], as the C1 cubic Hermite interpolant through
    lengths and rates, which reproduces a piecewise-quadratic l(t) (piecewise-constant l'', as
    ``optimal_deployment`` writes) exactly; its knots are then integrator restart times.

    ``times`` [s] strictly increasing from 0, ``lengths`` [m] positive, the first equal to the tether's
    unstretched length. After the last time the last length holds (rate and acceleration jump to 0
    there unless the table ends at rest). The interpolant is written as a sum of
    interval indicators times local cubics, plain SX, so the model differentiates it exactly and it
    compiles with the rest (a CasADi interpolant call would leave call nodes in the expressions).

    Attributes
    ----------
    times : tuple of float
        Knot times [s].
    lengths : tuple of float
        Unstretched lengths at the knots [m].
    source : str
        The file it was read from, for messages.
    rates : tuple of float or None
        Rates at the knots [m/s] (the Hermite form), or None (the C2 spline through the lengths).
    """

    times: tuple[float, ...]
    lengths: tuple[float, ...]
    source: str = ""
    kind: str = "table"
    rates: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "times", tuple(float(v) for v in self.times))
        object.__setattr__(self, "lengths", tuple(float(v) for v in self.lengths))
        if self.rates is not None:
            object.__setattr__(self, "rates", tuple(float(v) for v in self.rates))

    def knot_rates(self) -> tuple[float, ...]:
        """The slopes [m/s] at the knots of the replayed cubic: the table's own rates, or those of the
        not-a-knot C2 spline through its lengths (a cubic spline is the Hermite cubic of its slopes)."""
        if self.rates is not None:
            return self.rates
        import scipy.interpolate

        spline = scipy.interpolate.CubicSpline(self.times, self.lengths)
        return tuple(float(v) for v in spline(self.times, 1))

    def parameter_names(self) -> tuple[str, ...]:
        count = range(1, len(self.times) + 1)
        return tuple(f"{name}[{k}]" for name in ("times", "lengths", "rates") for k in count)

    def parameter_values(self) -> tuple[float, ...]:
        return self.times + self.lengths + self.knot_rates()

    def with_parameter(self, name: str, value: float) -> TabulatedProfile:
        column, _, index = name.partition("[")
        position = int(index.rstrip("]")) - 1
        values = {"times": list(self.times), "lengths": list(self.lengths), "rates": list(self.knot_rates())}
        values[column][position] = value
        rates = values["rates"] if column == "rates" or self.rates is not None else None
        return dataclasses.replace(self, times=values["times"], lengths=values["lengths"], rates=rates)

    @classmethod
    def symbolic(cls, t, initial_length, parameters):
        """Piecewise cubic Hermite in lengths and rates at the knots, written as a sum of interval
        indicators times local cubics: plain SX, so the model differentiates it exactly."""
        n = parameters.shape[0] // 3
        knots, lengths, rates = parameters[:n], parameters[n : 2 * n], parameters[2 * n : 3 * n]
        # Comparisons have zero derivative, so no kink from clipping enters l' or l'' at the knots.
        value = (t >= knots[n - 1]) * lengths[n - 1]
        for k in range(n - 1):
            inside = (t < knots[1]) if k == 0 else (t >= knots[k]) * (t < knots[k + 1])
            step = knots[k + 1] - knots[k]
            tau = t - knots[k]
            slope = (lengths[k + 1] - lengths[k]) / step
            c2 = (3.0 * slope - 2.0 * rates[k] - rates[k + 1]) / step
            c3 = (rates[k] + rates[k + 1] - 2.0 * slope) / step**2
            value += inside * (((c3 * tau + c2) * tau + rates[k]) * tau + lengths[k])
        return value

    def validate(self, where: str, initial_length: float) -> None:
        origin = f" (in {self.source})" if self.source else ""

        def check(condition: bool, message: str) -> None:
            require(condition, f"{where}.file", message + origin)

        check(len(self.times) == len(self.lengths), "times and lengths differ in number")
        if self.rates is not None:
            check(len(self.rates) == len(self.times), "times and rates differ in number")
            check(bool(np.all(np.isfinite(self.rates))), "has non-finite rates")
        check(len(self.times) >= 4, f"needs at least 4 rows (got {len(self.times)})")
        times, lengths = np.array(self.times), np.array(self.lengths)
        check(bool(np.all(np.isfinite(times)) and np.all(np.isfinite(lengths))), "has non-finite values")
        check(bool(np.all(np.diff(times) > 0)), "times must increase strictly")
        check(times[0] == 0.0, f"times must start at 0 (got {times[0]})")
        check(bool(np.all(lengths > 0)), "lengths must be positive")
        check(
            abs(lengths[0] - initial_length) <= 1e-6 * initial_length,
            f"first length {lengths[0]} differs from the tether's length {initial_length}",
        )

    def breakpoints(self, initial_length: float) -> tuple[float, ...]:
        return self.times[1:] if self.rates is not None else (self.times[-1],)

    @property
    def max_length(self) -> float:
        return float(max(self.lengths))

    def length_range(self, initial_length: float) -> tuple[float, float]:
        return float(min(self.lengths)), float(max(self.lengths))

    @classmethod
    def from_csv(cls, path: str | Path, value: str = "length", rate: str = "rate") -> TabulatedProfile:
        """Read columns ``t``, ``value`` and, if present, ``rate`` (header row) from a CSV file, e.g.
        one written by ``tethercontrol optimize-deployment`` or :meth:`to_csv` (a crawler's table of
        s: ``value = "s"``, ``rate = "s_dot"``)."""
        path = Path(path)
        columns = read_csv_columns(path)
        if "t" not in columns or value not in columns:
            raise SystemDefinitionError("file", f"{path}: needs columns 't' and '{value}' (got {', '.join(columns)})")
        rates = tuple(columns[rate]) if rate in columns else None
        return cls(tuple(columns["t"]), tuple(columns[value]), str(path), rates=rates)

    def to_csv(self, path: str | Path) -> None:
        """Write columns ``t``, ``length`` (and ``rate``) with a header row to ``path``; ``from_csv``
        reads it back."""
        columns, header = [self.times, self.lengths], "t,length"
        if self.rates is not None:
            columns, header = [*columns, self.rates], header + ",rate"
        np.savetxt(path, np.column_stack(columns), delimiter=",", header=header, comments="", fmt="%.12g")


PROFILE_KINDS: dict[str, type[LengthProfile]] = {
    "paper-eq32": PaperEq32,
    "constant-speed": ConstantSpeed,
    "table": TabulatedProfile,
}
LAW_KEYS = {"paper-eq32": ("duration", "start"), "constant-speed": ("duration", "ramp", "start")}  # besides the end


def profile_from_mapping(data: dict, where: str, base: Path | None = None, *, crawler: bool = False) -> LengthProfile:
    """Build a profile from its system-file table.

    Parameters
    ----------
    data
        The table: ``{kind = "paper-eq32", final_length = ..., duration = ..., start = ...}`` [m, s],
        ``{kind = "constant-speed", final_length = ..., duration = ..., ramp = ..., start = ...}``
        or ``{kind = "table", file = "profile.csv"}``.
    where
        Its key, for messages (``tethers[2].profile``).
    base
        The folder a relative ``file`` is read from (the system file's).
    crawler
        The law of a crawler's distance s travelled, from 0: ``distance`` [m] instead of
        ``final_length``, and table columns ``t, s[, s_dot]``.

    Returns
    -------
    LengthProfile
        A PaperEq32, ConstantSpeed or TabulatedProfile.

    Raises
    ------
    SystemDefinitionError
        Unknown kind or key, bad number, unreadable or malformed table; the message names the key.
    """
    require(isinstance(data, dict), where, f"must be a table (got {type(data).__name__})")
    kind = data.get("kind")
    require(
        isinstance(kind, str) and kind in PROFILE_KINDS, f"{where}.kind", f"must be one of {sorted(PROFILE_KINDS)} (got {kind!r})"
    )
    end = "distance" if crawler else "final_length"
    allowed = {"file"} if kind == "table" else {end, *LAW_KEYS[kind]}
    required = {"file"} if kind == "table" else {end, *LAW_KEYS[kind]} - {"start"}
    unknown = set(data) - allowed - {"kind"}
    require(not unknown, f"{where}.{sorted(unknown)[0]}" if unknown else where, "unknown key")
    missing = required - set(data)
    require(not missing, f"{where}.{sorted(missing)[0]}" if missing else where, "required")
    if kind == "table":
        require(isinstance(data["file"], str), f"{where}.file", f"must be a file name (got {data['file']!r})")
        path = Path(data["file"])
        if not path.is_absolute() and base is not None:
            path = base / path
        try:
            return TabulatedProfile.from_csv(path, *(("s", "s_dot") if crawler else ()))
        except SystemDefinitionError as exc:
            raise SystemDefinitionError(f"{where}.file", exc.reason) from None
    numbers = {("final_length" if k == end else k): v for k, v in data.items() if k != "kind"}
    return PROFILE_KINDS[kind](**numbers)
