"""Limits and weights shared by every controller family.

:class:`Limits` holds every limit a family may respect:

* ``bounds``: hard bounds (low, high) [N] on inputs, by input kind (``"tension"``: every reel tension,
  ``"thrust"``: every thrust component) or by input name (``"thrust_4_z"``); a name overrides its
  kind. A side given as None (or an infinity) is open.
* ``tension_window``: (low, high) [N] on the tether tension at both ends of every tether.
* ``length_excursion``: |l - l0| [m] of every reel length from the operating point.
* ``reel_rate`` [m/s] and ``reel_acceleration`` [m/s^2]: |l'| and |l''| of a deployed tether.

A family holds the limits it can and refuses the others (``check``): a limit is never silently
ignored. Which family holds which, and how (clipped, hard or soft constraint), is in each family's
docstring. A family's default limits are ``DEFAULT_LIMITS`` (reel tensions >= 0: a tether can only
pull) unless it says otherwise.

``weights`` of every family are a mapping name -> number that overrides the family's documented
defaults (:func:`merged_weights`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields

import numpy as np

from tethercontrol import checks
from tethercontrol.errors import InputError, UnknownNameError

INPUT_KINDS = ("tension", "drive", "thrust")
Bound = tuple[float | None, float | None]


def _side(value, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or math.isnan(value):
        raise InputError(where, f"must be a number or None (got {value!r})")
    return None if math.isinf(value) else float(value)


def _pair(value, where: str) -> Bound:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise InputError(where, f"must be a pair (low, high) (got {value!r})")
    low, high = _side(value[0], f"{where}[0]"), _side(value[1], f"{where}[1]")
    if low is not None and high is not None and low > high:
        raise InputError(where, f"low {low} is above high {high}")
    return low, high


def _positive(value, where: str) -> float | None:
    if value is None:
        return None
    number = _side(value, where)
    if number is None or number <= 0:
        raise InputError(where, f"must be a finite number > 0 or None (got {value!r})")
    return number


@dataclass(frozen=True)
class Limits:
    """Input bounds and tether limits (module docstring); a family refuses the ones it cannot hold.

    Attributes
    ----------
    bounds : mapping of str to (float or None, float or None)
        Hard (low, high) bounds [N] by input kind (``"tension"``, ``"drive"``, ``"thrust"``) or input
        name (a name overrides its kind); None or an infinity is an open side.
    tension_window : (float or None, float or None)
        (low, high) on the tension at both ends of every tether [N].
    length_excursion : float or None
        Largest |l - l0| of every reel length from the operating point [m].
    reel_rate : float or None
        Largest |l'| of a deployed tether [m/s].
    reel_acceleration : float or None
        Largest |l''| of a deployed tether [m/s^2].

    Raises
    ------
    InputError
        A limit that is not a number or None, a pair with low above high, or a non-positive
        length or reel limit; the message names the field (``limits.bounds['thrust'][1]``).
    """

    bounds: Mapping[str, Bound] = field(default_factory=dict)
    tension_window: Bound = (None, None)
    length_excursion: float | None = None
    reel_rate: float | None = None
    reel_acceleration: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.bounds, Mapping):
            raise InputError("limits.bounds", f"must be a mapping input name or kind -> (low, high) (got {self.bounds!r})")
        checked = {str(key): _pair(value, f"limits.bounds[{key!r}]") for key, value in self.bounds.items()}
        object.__setattr__(self, "bounds", checked)
        object.__setattr__(self, "tension_window", _pair(self.tension_window, "limits.tension_window"))
        for name in ("length_excursion", "reel_rate", "reel_acceleration"):
            object.__setattr__(self, name, _positive(getattr(self, name), f"limits.{name}"))

    def set_fields(self) -> list[str]:
        """The names of the limits that are given (not open)."""
        return [f.name for f in fields(self) if getattr(self, f.name) not in (None, {}, (None, None))]

    def check(self, family: str, supported: Iterable[str]) -> None:
        """Raise an InputError naming every given limit that ``family`` cannot hold."""
        refused = [name for name in self.set_fields() if name not in set(supported)]
        if refused:
            names = ", ".join(f"limits.{name}" for name in refused)
            raise InputError(names, f"{family} cannot hold {'it' if len(refused) == 1 else 'them'}; see its docstring")

    def input_bounds(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds [N] of the inputs ``names`` (-inf/inf where open). A key of
        ``bounds`` must be an input kind or one of ``names``."""
        unknown = [key for key in self.bounds if key not in INPUT_KINDS and key not in names]
        if unknown:
            raise InputError(
                "limits.bounds",
                f"{unknown} is neither an input kind ({', '.join(INPUT_KINDS)}) nor one of the inputs {list(names)}",
            )
        low, high = np.full(len(names), -np.inf), np.full(len(names), np.inf)
        for k, name in enumerate(names):
            pair = self.bounds.get(name, self.bounds.get(name.split("_")[0], (None, None)))
            low[k] = -np.inf if pair[0] is None else pair[0]
            high[k] = np.inf if pair[1] is None else pair[1]
        return low, high


DEFAULT_LIMITS = Limits(bounds={"tension": (0.0, None)})


def checked_limits(limits: object) -> Limits:
    """``limits`` itself, or :data:`DEFAULT_LIMITS` for None; anything else is an InputError naming
    ``limits``."""
    if limits is None:
        return DEFAULT_LIMITS
    checks.instance(
        limits, "limits", Limits, "a tethercontrol.controllers.Limits or None, e.g. Limits(bounds={'tension': (0.0, 500.0)})"
    )
    return limits  # type: ignore[return-value]


def merged_weights(
    defaults: Mapping[str, float], overrides: Mapping[str, float] | None, what: str = "weights"
) -> dict[str, float]:
    """A family's weights: its documented defaults with the caller's overrides applied.

    Parameters
    ----------
    defaults
        Name -> default weight.
    overrides
        Name -> weight; every name must be one of ``defaults``, every weight finite and >= 0.
    what
        The argument's name, for messages.

    Returns
    -------
    dict of str to float
        The merged weights.

    Raises
    ------
    InputError
        An unknown name (the message lists the known ones) or a bad weight.
    """
    merged = dict(defaults)
    for name, value in (overrides or {}).items():
        if name not in merged:
            raise UnknownNameError(what, f"unknown name {name!r}; known: {', '.join(merged)}")
        merged[name] = checks.non_negative_number(value, f"{what}[{name!r}]")
    return merged


def open_as_none(value: float | None) -> float | None:
    """A bound as JSON: the number, or None for an open side (None or an infinity)."""
    return None if value is None or not math.isfinite(value) else float(value)


def weights_and_bounds(
    state_names: Sequence[str], input_names: Sequence[str], q: np.ndarray, r: np.ndarray, low: np.ndarray, high: np.ndarray
) -> dict:
    """A quadratic design's weights and input bounds as JSON-ready mappings by name:
    ``state_weights`` and ``input_weights`` (the diagonals of Q and R [1 per SI unit squared]),
    ``low`` and ``high`` [N] (None where open)."""
    return {
        "state_weights": dict(zip(state_names, np.diag(q).astype(float).tolist(), strict=True)),
        "input_weights": dict(zip(input_names, np.diag(r).astype(float).tolist(), strict=True)),
        "low": {name: open_as_none(value) for name, value in zip(input_names, low, strict=True)},
        "high": {name: open_as_none(value) for name, value in zip(input_names, high, strict=True)},
    }
