"""Prescribed length laws l(t) for tethers with ``length_control = "prescribed"``.

A profile is written once as a CasADi expression of time, so the model differentiates it exactly
(l-dot and l-double-dot enter the equations of motion through automatic differentiation).
Times in s, lengths in m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .system import SystemDefinitionError, _finite_number, _require


class LengthProfile:
    """Interface: ``expression(t, initial_length)`` -> l(t) as a CasADi expression of scalar ``t``."""

    kind: str = ""

    def expression(self, t: ca.SX, initial_length: float) -> ca.SX:
        raise NotImplementedError

    def validate(self, where: str, initial_length: float) -> None:
        raise NotImplementedError

    @property
    def max_length(self) -> float:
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


@dataclass(frozen=True)
class PaperEq32(LengthProfile):
    """The paper's Eq. (32): l = l0 + (dl/T) [tau - T/(2 pi) sin(2 pi tau/T)], tau = t - start in [0, T].

    Rate and acceleration are zero at both ends (the law is C2). ``final_length`` [m], ``duration`` T [s],
    ``start`` [s]. The deployer's mass follows m = m0 - rho (l - l0) (Eq. 32, third line).
    """

    final_length: float
    duration: float
    start: float = 0.0
    kind: str = "paper-eq32"

    def expression(self, t: ca.SX, initial_length: float) -> ca.SX:
        tau = ca.fmin(ca.fmax(t - self.start, 0.0), self.duration)
        delta = self.final_length - initial_length
        period = self.duration
        return initial_length + delta / period * (tau - period / (2.0 * math.pi) * ca.sin(2.0 * math.pi * tau / period))

    def validate(self, where: str, initial_length: float) -> None:
        final = _finite_number(self.final_length, f"{where}.final_length")
        _require(final > 0.0, f"{where}.final_length", f"must be positive (got {final})")
        duration = _finite_number(self.duration, f"{where}.duration")
        _require(duration > 0.0, f"{where}.duration", f"must be positive (got {duration})")
        start = _finite_number(self.start, f"{where}.start")
        _require(start >= 0.0, f"{where}.start", f"must be >= 0 (got {start})")
        del initial_length

    @property
    def max_length(self) -> float:
        return float(self.final_length)

    def peak_rate(self, initial_length: float) -> float:
        """Largest |l-dot| [m/s] = 2 |dl| / T, reached at mid-deployment."""
        return 2.0 * abs(self.final_length - initial_length) / self.duration


PROFILE_KINDS: dict[str, type[LengthProfile]] = {"paper-eq32": PaperEq32}


def profile_from_mapping(data: dict, where: str) -> LengthProfile:
    """Build a profile from its system-file table, e.g. ``{kind = "paper-eq32", final_length = ...}``."""
    _require(isinstance(data, dict), where, f"must be a table (got {type(data).__name__})")
    kind = data.get("kind")
    _require(kind in PROFILE_KINDS, f"{where}.kind", f"must be one of {sorted(PROFILE_KINDS)} (got {kind!r})")
    cls = PROFILE_KINDS[kind]
    allowed = {"final_length", "duration", "start"}
    unknown = set(data) - allowed - {"kind"}
    _require(not unknown, f"{where}.{sorted(unknown)[0]}" if unknown else where, "unknown key")
    missing = {"final_length", "duration"} - set(data)
    _require(not missing, f"{where}.{sorted(missing)[0]}" if missing else where, "required")
    try:
        return cls(**{k: v for k, v in data.items() if k != "kind"})
    except TypeError as exc:  # pragma: no cover - guarded by the key checks above
        raise SystemDefinitionError(where, str(exc)) from exc
