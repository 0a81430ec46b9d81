"""Which samples of a sampled controller get a fresh reading of each sensor, and how old it is: the
:class:`ReadingPattern` of sensors with their own periods and latencies (docs/sensors.md, "Controllers
that see only sensors" and "Periods between samples").

A sensor of period P and latency L is read at the instants j P - L (j = 0, 1, ...) and each reading
reaches the controller L after it is taken, so the sample t_k = k T is given the newest one, taken
at j_k P - L with j_k = floor(k T / P) (at t = 0 where that is before the run). P / T must be a
ratio p / q of whole numbers (to 1e-9 relative, q <= ``MAX_DENOMINATOR``): then k T - j_k P =
T r_k / q with r_k = (k q) mod p, the reading is fresh where r_k < q (j_k > j_k-1; k = 0 always)
and its age is a_k = L + T r_k / q. The pattern repeats every p samples; all sensors' together every
M = lcm(p_i) samples, the hyper-period. A period P = m T (p = m, q = 1) gives fresh readings at
k = 0, m, 2m, ..., each L old; a period shorter than T (p < q) a fresh one at every sample, up to P
older than L; an unset period is T.

For the filters a fresh reading's age is a = d T - delta: d = ceil(a / T) samples back and delta in
[0, T) [s] after that sample (d = a / T and delta = 0 where a is a whole number of samples, to 1e-9).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from tethercontrol.errors import InputError

MAX_DENOMINATOR = 1000  # the largest q of a period's ratio p / q to the sample time
_WHOLE = 1e-9  # relative: a ratio within this of a whole number (or of p / q) is taken as one


def whole_samples(seconds: float, sample_time: float) -> int | None:
    """``seconds`` as a whole number of samples of ``sample_time`` [s] (to 1e-9 relative); None if it is not one."""
    ratio = seconds / sample_time
    count = round(ratio)
    return int(count) if abs(ratio - count) <= _WHOLE * max(1.0, ratio) else None


def period_ratio(period: float | None, sample_time: float, field: str) -> tuple[int, int]:
    """(p, q): a sensor's ``period`` [s] over the ``sample_time`` [s] as a reduced ratio of whole
    numbers (1, 1 where it is unset); InputError naming ``field`` where there is none with
    q <= ``MAX_DENOMINATOR``."""
    if period is None:
        return 1, 1
    ratio = period / sample_time
    fraction = Fraction(ratio).limit_denominator(MAX_DENOMINATOR)
    if fraction <= 0 or abs(ratio - float(fraction)) > _WHOLE * ratio:
        raise InputError(
            field,
            f"{period:g} s is not a ratio p / q (q <= {MAX_DENOMINATOR}) of the controller's sample time {sample_time:g} s: "
            "its readings would fall at a different phase of every sample",
        )
    return fraction.numerator, fraction.denominator


@dataclass(frozen=True)
class ReadingPattern:
    """The readings of ``sensors`` (each's ``sample_period`` and ``latency``) at the samples of
    ``sample_time`` [s] (module docstring).

    Attributes
    ----------
    sample_time : float
        T [s].
    ratios : tuple of (int, int)
        Each sensor's period over T as (p, q).
    latencies : tuple of float
        Each sensor's L [s].
    """

    sample_time: float
    ratios: tuple[tuple[int, int], ...]
    latencies: tuple[float, ...]

    @classmethod
    def of(cls, sensors: Sequence, sample_time: float, owner: str = "sensors") -> ReadingPattern:
        """The pattern of ``sensors`` (``tc.Sensor``) at ``sample_time`` [s]; a period without a
        ratio is an InputError naming ``<owner>[k].sample_period``."""
        ratios = tuple(period_ratio(s.sample_period, sample_time, f"{owner}[{k}].sample_period") for k, s in enumerate(sensors))
        return cls(float(sample_time), ratios, tuple(float(s.latency) for s in sensors))

    @property
    def hyper_period(self) -> int:
        """M = lcm(p_i) [samples]: the pattern repeats after it."""
        return math.lcm(*(p for p, _ in self.ratios))

    @property
    def periods(self) -> tuple[float, ...]:
        """Each sensor's period in samples, p / q (1 where unset; a whole number for P = m T)."""
        return tuple(p if q == 1 else p / q for p, q in self.ratios)

    @property
    def delays(self) -> tuple[int, ...]:
        """Each sensor's latency as d T - delta: its d [samples] (the age of a reading fresh at its own sample)."""
        return tuple(self._split(lag)[0] for lag in self.latencies)

    @property
    def offsets(self) -> tuple[float, ...]:
        """Each sensor's latency as d T - delta: its delta [s] (0 for a whole number of samples)."""
        return tuple(self._split(lag)[1] for lag in self.latencies)

    @property
    def depth(self) -> int:
        """D: the most samples back any fresh reading is (the filters keep D past states)."""
        oldest = [lag + self.sample_time * (min(p, q) - 1) / q for (p, q), lag in zip(self.ratios, self.latencies, strict=True)]
        return max(self._split(age)[0] for age in oldest)

    def at(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(fresh, age): at sample k, whether each sensor's newest reading is new, and its age [s]."""
        r = np.array([(k * q) % p for p, q in self.ratios])
        q = np.array([q for _, q in self.ratios])
        return r < q, np.array(self.latencies) + self.sample_time * r / q

    def phase(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(fresh, delays, offsets) at sample k: each fresh reading's age as d T - delta (module
        docstring), d and delta 0 for the sensors not fresh there."""
        fresh, ages = self.at(k)
        split = [self._split(age) if new else (0, 0.0) for new, age in zip(fresh, ages, strict=True)]
        return fresh, np.array([d for d, _ in split], int), np.array([delta for _, delta in split])

    def _split(self, age: float) -> tuple[int, float]:
        whole = whole_samples(age, self.sample_time)
        if whole is not None:
            return whole, 0.0
        d = math.ceil(age / self.sample_time)
        return d, d * self.sample_time - age
