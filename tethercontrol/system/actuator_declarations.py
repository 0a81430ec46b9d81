"""What a system's actuators can follow: :class:`Actuator`, one per model input (a reel motor on
``tension_j``, a crawler drive on ``drive_k``, a thruster axis on ``thrust_i_x|y|z``), with the
bandwidth of the first-order lag between the command and the force the plant sees (docs/sensors.md,
"Actuators"). A design is checked against them (``tethercontrol.analysis.actuation``); the
nonlinear simulator applies commands as they are.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from tethercontrol import checks
from tethercontrol.errors import InputError

__all__ = ["Actuator"]

_INPUT = re.compile(r"^(tension_\d+|drive_\d+|thrust_\d+_[xyz])$")


@dataclass(frozen=True)
class Actuator:
    """The lag u' = bandwidth (u_c - u) between the command u_c of ``input`` and its force u.

    Attributes
    ----------
    input : str
        The model input it drives (``tension_1``, ``drive_3``, ``thrust_4_y``).
    bandwidth : float
        The lag's corner frequency [rad/s], > 0: a command step reaches 63 % in 1 / bandwidth s.
    """

    input: str
    bandwidth: float

    def __post_init__(self):
        if not isinstance(self.input, str) or not _INPUT.match(self.input):
            raise InputError("input", f"must be a model input such as 'tension_1' or 'thrust_4_y' (got {self.input!r})")
        object.__setattr__(self, "bandwidth", checks.positive_number(self.bandwidth, "bandwidth"))
