"""Argument checks shared by the Python API (and the command line): each returns the value in its
plain Python form or raises :class:`~tethercontrol.errors.InputError` naming the argument as the
caller wrote it (``duration``, ``t_eval``, ``weights['theta_1']``) and what was expected.

Numbers are accepted in any real type (``int``, ``float``, numpy scalars) but never as a bool;
integers in any integral type (``np.int64`` included). Nothing is clipped or dropped: a value out of
range is refused.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence

import numpy as np

from tethercontrol.errors import InputError, UnknownNameError


def _is_real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _is_integer(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _number(value: object, field: str, expected: str, accept) -> float:
    """``value`` as a float when it is a real number for which ``accept(number)`` holds; else an
    InputError saying it must be ``expected``."""
    if not _is_real(value):
        raise InputError(field, f"must be {expected} (got {value!r})")
    number = float(value)  # type: ignore[arg-type]
    if not (math.isfinite(number) and accept(number)):
        raise InputError(field, f"must be {expected} (got {number})")
    return number


def finite_number(value: object, field: str) -> float:
    """``value`` as a float: a real number that is neither NaN nor infinite."""
    return _number(value, field, "a finite number", lambda number: True)


def positive_number(value: object, field: str) -> float:
    """``value`` as a float: finite and > 0 (a duration [s], a tolerance, a sample time [s])."""
    return _number(value, field, "a finite number > 0", lambda number: number > 0.0)


def non_negative_number(value: object, field: str) -> float:
    """``value`` as a float: finite and >= 0 (a weight)."""
    return _number(value, field, "a finite number >= 0", lambda number: number >= 0.0)


def integer(value: object, field: str, minimum: int, maximum: int | None = None) -> int:
    """``value`` as an int: an integer (numpy's too) in ``minimum`` .. ``maximum`` (inclusive)."""
    span = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
    if not _is_integer(value):
        raise InputError(field, f"must be an integer {span} (got {value!r})")
    number = int(value)  # type: ignore[call-overload]
    if number < minimum or (maximum is not None and number > maximum):
        raise InputError(field, f"must be an integer {span} (got {number})")
    return number


def boolean(value: object, field: str, *, allow_none: bool = False) -> bool | None:
    """``value`` as a bool: True or False (numpy's too), or None when ``allow_none``. A truthy
    string such as ``'no'`` is refused rather than read as True."""
    if value is None and allow_none:
        return None
    if not isinstance(value, (bool, np.bool_)):
        expected = "True, False or None" if allow_none else "True or False"
        raise InputError(field, f"must be {expected} (got {value!r})")
    return bool(value)


def one_of(value: object, field: str, choices: Sequence[str]) -> str:
    """``value``, which must be one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(field, f"must be one of {', '.join(repr(c) for c in choices)} (got {value!r})")
    return value


def distinct(values: Sequence[str], field: str) -> None:
    """Refuse a name given more than once (it would repeat a row, a column or an input)."""
    chosen = list(values)
    repeated = sorted({name for name in chosen if chosen.count(name) > 1})
    if repeated:
        raise InputError(field, f"{', '.join(repeated)} given more than once")


def names(values: object, field: str, known: Sequence[str], *, what: str = "name") -> tuple[str, ...]:
    """``values`` as a tuple of strings: a non-empty sequence (not a single string) of distinct
    names, each one of ``known`` (else an UnknownNameError, which lists them)."""
    example = f", e.g. [{known[0]!r}]" if known else ""
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise InputError(field, f"must be a list of {what}s{example} (got {values!r})")
    chosen = tuple(values)
    if not chosen:
        raise InputError(field, f"choose at least one {what}{example}")
    unknown = [name for name in chosen if name not in known]
    if unknown:
        raise UnknownNameError(field, f"unknown {what}s {unknown}; available: {', '.join(known)}")
    distinct(chosen, field)
    return chosen


def times(values: object, field: str, start: float, stop: float) -> np.ndarray:
    """``values`` as a float array: a non-empty one-dimensional sequence of finite, strictly
    increasing times [s] within [``start``, ``stop``]."""
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, f"must be a sequence of times [s] (got {values!r})") from None
    if array.ndim != 1 or array.size == 0:
        raise InputError(field, f"must be a non-empty one-dimensional sequence of times [s] (got shape {array.shape})")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise InputError(field, f"must be finite times (entry {bad[0]} is {array[bad[0]]})")
    step = np.flatnonzero(np.diff(array) <= 0.0)
    if step.size:
        k = step[0]
        raise InputError(field, f"must be strictly increasing (entry {k + 1}, {array[k + 1]:g} s, follows {array[k]:g} s)")
    if array[0] < start or array[-1] > stop:
        raise InputError(field, f"must lie in [{start:g}, {stop:g}] s (got {array[0]:g} .. {array[-1]:g} s)")
    return array


def vector(values: object, field: str, size: int) -> np.ndarray:
    """``values`` as a float array of ``size`` finite entries (a state or an input vector, SI)."""
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, f"must be {size} numbers (got {values!r:.80})") from None
    if array.shape != (size,):
        raise InputError(field, f"must be {size} numbers (got shape {array.shape})")
    if not np.all(np.isfinite(array)):
        raise InputError(field, f"must be finite (entry {int(np.flatnonzero(~np.isfinite(array))[0])} is not)")
    return array


def instance(value: object, field: str, types: type | tuple[type, ...], expected: str) -> None:
    """Refuse ``value`` unless it is one of ``types``; ``expected`` says what in words."""
    if not isinstance(value, types):
        raise InputError(field, f"must be {expected} (got {type(value).__name__}: {value!r:.80})")
