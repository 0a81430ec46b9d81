"""What a system's actuators can follow: :class:`Actuator`, one per model input (a reel motor on
``tension_j``, a crawler drive on ``drive_k``, a thruster axis on ``thrust_i_x|y|z``), with the
bandwidth of the first-order lag between the command and the force the plant sees, a rate limit, an
acceleration limit (a second-order element), a latency (a pure delay of the command) and, for
thrusters, a minimum impulse bit (docs/sensors.md, "Actuators"). A design is checked against the lags
(``tethercontrol.analysis.actuation``); ``tc.simulate(..., actuators=)`` integrates them
(``tethercontrol.sim.actuation``).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from tethercontrol import checks
from tethercontrol.errors import InputError

__all__ = ["Actuator", "checked_actuators"]

_INPUT = re.compile(r"^(tension_\d+|drive_\d+|thrust_\d+_[xyz])$")


RATE_LOOP = 10.0  # an acceleration-limited actuator's rate loop: its bandwidth over the lag's (docs/decisions.md)


@dataclass(frozen=True)
class Actuator:
    """The lag u' = clip(bandwidth (u_c - u), -rate_limit, rate_limit) between the command u_c of
    ``input`` and its force u.

    With an ``acceleration_limit`` A the force's rate r = u' is a state of its own, following that
    wanted rate through a loop ``RATE_LOOP`` (10) times faster than the lag whose own rate of change
    is limited: r' = clip(10 bandwidth (clip(bandwidth (u_c - u), -rate_limit, rate_limit) - r), -A, A),
    so |u''| <= A and |u'| <= rate_limit. A ``latency`` L delays the command: the lag follows
    u_c(t - L). An ``impulse_bit`` b quantizes a thruster's command per sample period T: the
    thruster is given n b / T over the period, n = round((u_c T + e) / b), e the impulse left over
    from the earlier samples (|e| <= b / 2; the sum of the given impulses is the sum of the commanded
    ones within b / 2).

    Attributes
    ----------
    input : str
        The model input it drives (``tension_1``, ``drive_3``, ``thrust_4_y``).
    bandwidth : float
        The lag's corner frequency [rad/s], > 0: a command step reaches 63 % in 1 / bandwidth s.
    rate_limit : float or None
        The fastest the force can change [N/s], > 0 (a reel motor's torque rate); None: no limit. The
        linear check leaves it out (it is not linear); the simulator holds it.
    acceleration_limit : float or None
        The largest second derivative of the force [N/s^2], > 0 (how fast a reel motor's torque rate
        can itself change); None: none, and no rate state (the first-order lag). The linear check
        keeps the second-order element (the rate loop) and leaves the limit out; the simulator holds both.
    latency : float
        The delay [s], >= 0, between issuing a command and the actuator receiving it. The simulator
        holds it for a sampled controller (each held value arrives ``latency`` s after its sample) and
        refuses it under a continuous one; the linear check of a continuous design takes it as the
        first-order Pade approximation (1 - s L / 2) / (1 + s L / 2).
    impulse_bit : float or None
        A thruster's minimum impulse bit [N s], > 0, on a ``thrust_*`` input of a sampled controller
        (the rule above); None: the command as it is. The linear check leaves it out.
    """

    input: str
    bandwidth: float
    rate_limit: float | None = None
    acceleration_limit: float | None = None
    latency: float = 0.0
    impulse_bit: float | None = None

    def __post_init__(self):
        if not isinstance(self.input, str) or not _INPUT.match(self.input):
            raise InputError("input", f"must be a model input such as 'tension_1' or 'thrust_4_y' (got {self.input!r})")
        object.__setattr__(self, "bandwidth", checks.positive_number(self.bandwidth, "bandwidth"))
        for field in ("rate_limit", "acceleration_limit", "impulse_bit"):
            if getattr(self, field) is not None:
                object.__setattr__(self, field, checks.positive_number(getattr(self, field), field))
        object.__setattr__(self, "latency", checks.non_negative_number(self.latency, "latency"))
        if self.impulse_bit is not None and not self.input.startswith("thrust_"):
            raise InputError("impulse_bit", f"applies to thrust inputs only (got it on {self.input!r})")

    def limits(self) -> list[str]:
        """Its limits as words with units (``rate 50 N/s``, ``latency 0.5 s``), for listings."""
        words = [f"rate {self.rate_limit:g} N/s"] if self.rate_limit is not None else []
        words += [f"acceleration {self.acceleration_limit:g} N/s^2"] if self.acceleration_limit is not None else []
        words += [f"latency {self.latency:g} s"] if self.latency else []
        return words + ([f"impulse bit {self.impulse_bit:g} N s"] if self.impulse_bit is not None else [])


def checked_actuators(actuators: Sequence[Actuator] | None, input_names: Sequence[str], owner: str) -> tuple[Actuator, ...]:
    """``actuators`` (None: none) as a tuple, each on one of ``input_names`` (the inputs of the
    ``owner``: "model", "design") and at most one per input; else an InputError naming
    ``actuators`` or ``actuators[k].input``."""
    if actuators is None:
        return ()
    if isinstance(actuators, (str, bytes, Actuator)) or not all(isinstance(a, Actuator) for a in actuators):
        raise InputError("actuators", f"must be a list of tc.Actuator (got {actuators!r:.80})")
    seen: set[str] = set()
    for k, actuator in enumerate(actuators):
        if actuator.input not in input_names:
            raise InputError(
                f"actuators[{k}].input", f"{actuator.input!r} is not an input of the {owner} (inputs: {', '.join(input_names)})"
            )
        if actuator.input in seen:
            raise InputError(f"actuators[{k}].input", f"{actuator.input!r} has two actuators")
        seen.add(actuator.input)
    return tuple(actuators)
