"""What a system's actuators can follow: :class:`Actuator`, one per model input (a reel motor on
``tension_j``, a crawler drive on ``drive_k``, a thruster axis on ``thrust_i_x|y|z``), with the
bandwidth of the first-order lag between the command and the force the plant sees, and a rate limit
(docs/sensors.md, "Actuators"). A design is checked against the lags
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


@dataclass(frozen=True)
class Actuator:
    """The lag u' = clip(bandwidth (u_c - u), -rate_limit, rate_limit) between the command u_c of
    ``input`` and its force u.

    Attributes
    ----------
    input : str
        The model input it drives (``tension_1``, ``drive_3``, ``thrust_4_y``).
    bandwidth : float
        The lag's corner frequency [rad/s], > 0: a command step reaches 63 % in 1 / bandwidth s.
    rate_limit : float or None
        The fastest the force can change [N/s], > 0 (a reel motor's torque rate); None: no limit. The
        linear check leaves it out (it is not linear); the simulator holds it.
    """

    input: str
    bandwidth: float
    rate_limit: float | None = None

    def __post_init__(self):
        if not isinstance(self.input, str) or not _INPUT.match(self.input):
            raise InputError("input", f"must be a model input such as 'tension_1' or 'thrust_4_y' (got {self.input!r})")
        object.__setattr__(self, "bandwidth", checks.positive_number(self.bandwidth, "bandwidth"))
        if self.rate_limit is not None:
            object.__setattr__(self, "rate_limit", checks.positive_number(self.rate_limit, "rate_limit"))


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
