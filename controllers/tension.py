"""Classic reel-tension laws for one tension-controlled tether (``length_control = "tension"``).

Both act on tether j's reel tension T_j [N] and follow a commanded length l_c(t) [m] given as a length profile
(``tethercontrol.system.profiles``); m* [kg] = T_eq / (3 Omega^2 l) is the effective end mass at the stationkeeping
equilibrium. :class:`RuppTensionLaw`, Rupp's length/rate law:
T = m* Omega^2 [3 l_c + k_l (l - l_c) + k_r (l' - l_c')/Omega]; :class:`LibrationTensionLaw` adds in-plane
libration feedback: T = Rupp - m* Omega^2 l [k_a theta + k_w theta'/Omega]. Built like every family
(``tethercontrol.controllers``), on one reel::

    law = tc.controllers.rupp(system, ["tension_1"], profile=PaperEq32(...), weights={...}, limits=Limits(...))
    law = tc.controllers.libration_feedback(system, ["tension_1"], profile=..., weights={...}, limits=...)

``system``: the system or its Model; ``inputs``: the one reel tension ``tension_j`` of a tension-controlled tether;
``weights``: the gains (:data:`RUPP_GAINS`, :data:`LIBRATION_GAINS`: k_length, k_rate, and k_angle, k_angle_rate);
``limits.bounds`` clip the tension (default: >= 0, a tether can only pull); other limits are refused. A tabulated
profile replays an optimal deployment (``tc.controllers.optimal_deployment(...).profile()``) through the reel. The law
returns the absolute reel tension and is integrated inside the simulator's DAE; gains, m*, Omega and the bounds are
DAE parameters. The laws' sources and why the default gains: docs/decisions.md, "Tension laws: default gains from the
linearised radial and libration motion".
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.equilibrium import reference_equilibrium
from tethercontrol.controllers.limits import Limits, checked_limits, merged_weights, open_as_none
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model, model_of
from tethercontrol.sim.contract import ContinuousController
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.profiles import LengthProfile

RUPP_GAINS = {"k_length": 4.0, "k_rate": 1.4}
LIBRATION_GAINS = {**RUPP_GAINS, "k_angle": 0.0, "k_angle_rate": 1.0}


def effective_mass(model: Model, tether: int) -> float:
    """The effective mass of Rupp's law for one tether.

    Parameters
    ----------
    model
        The model.
    tether
        The tether, 1-based.

    Returns
    -------
    float
        m* = T_eq / (3 Omega^2 l) [kg] at the stationkeeping equilibrium (T_eq at s = 0).
    """
    _, eq = reference_equilibrium(model)
    omega = model.system.orbit.mean_motion
    return float(eq.tension[tether - 1] / (3.0 * omega**2 * model.system.tethers[tether - 1].length))


def checked_profile(profile: object, initial_length: float, field: str = "profile") -> LengthProfile:
    """``profile``, checked as a system file's profile is (``LengthProfile.validate``: finite
    numbers, lengths and durations > 0) for a tether of ``initial_length`` [m]; errors name
    ``profile.<field>``."""
    if profile is None:
        raise InputError(field, "required: the commanded length l_c(t), e.g. PaperEq32(final_length=2e3, duration=6000.0)")
    checks.instance(profile, field, LengthProfile, "a length profile (tethercontrol.system.profiles), e.g. PaperEq32(...)")
    profile.validate(field, initial_length)  # type: ignore[union-attr]
    return profile  # type: ignore[return-value]


@dataclass
class RuppTensionLaw(ContinuousController):
    """T = m* Omega^2 [3 l_c + k_l (l - l_c) + k_r (l' - l_c')/Omega] on tether ``tether``, clipped to
    ``floor`` <= T <= ``ceiling`` [N] (module docstring); built by :func:`rupp`."""

    tether: int
    profile: LengthProfile
    initial_length: float
    effective_mass: float
    orbital_rate: float
    gains: Mapping[str, float]
    floor: float
    ceiling: float

    def __post_init__(self) -> None:
        self.input_names = (f"tension_{self.tether}",)

    @property
    def design(self) -> RuppTensionLaw:
        """The law is its own design: its numbers are its fields (:meth:`to_dict`)."""
        return self

    def to_dict(self) -> dict:
        """JSON-ready: ``family`` (the class), ``input_names``, ``tether``, ``profile`` (its repr),
        ``initial_length`` [m], ``effective_mass`` m* [kg], ``orbital_rate`` Omega [rad/s],
        ``gains`` (dimensionless, by name), ``floor`` and ``ceiling`` [N] (None where open)."""
        return {
            "family": type(self).__name__,
            "input_names": list(self.input_names),
            "tether": self.tether,
            "profile": repr(self.profile),
            "initial_length": float(self.initial_length),
            "effective_mass": float(self.effective_mass),
            "orbital_rate": float(self.orbital_rate),
            "gains": {name: float(value) for name, value in self.gains.items()},
            "floor": open_as_none(self.floor),
            "ceiling": open_as_none(self.ceiling),
        }

    def to_dataframe(self):
        """The gains as a table: index ``gain`` (``k_length``, ``k_rate``, ...), column ``value``
        (dimensionless)."""
        import pandas as pd

        return pd.DataFrame({"value": list(self.gains.values())}, index=pd.Index(list(self.gains), name="gain"))

    def structure(self) -> tuple:
        return (type(self).__name__, self.tether, repr(self.profile), self.initial_length)

    def parameters(self) -> np.ndarray:
        return np.array([self.effective_mass, self.orbital_rate, self.floor, self.ceiling, *self.gains.values()])

    def _extra_terms(self, model: Model, x: ca.SX, p: ca.SX, length: ca.SX) -> ca.SX:
        return ca.SX(0.0)

    def commanded(self, t: ca.SX) -> tuple[ca.SX, ca.SX]:
        length = self.profile.expression(t, self.initial_length)
        return length, ca.jacobian(length, t)

    def law(self, model: Model, x: ca.SX, t: ca.SX, p: ca.SX) -> ca.SX:
        mass, omega, floor, ceiling, k_length, k_rate = (p[k] for k in range(6))
        sl = model.coordinates.tethers[self.tether - 1]
        length, rate = x[sl.length], x[model.n_q + sl.length]
        command, command_rate = self.commanded(t)
        tension = mass * omega**2 * (3.0 * command + k_length * (length - command) + k_rate * (rate - command_rate) / omega)
        tension += self._extra_terms(model, x, p, length)
        return ca.fmin(ca.fmax(tension, floor), ceiling)


@dataclass
class LibrationTensionLaw(RuppTensionLaw):
    """Rupp's law minus in-plane libration feedback m* Omega^2 l [k_a theta + k_w theta'/Omega];
    built by :func:`libration_feedback`."""

    def _extra_terms(self, model: Model, x: ca.SX, p: ca.SX, length: ca.SX) -> ca.SX:
        mass, omega, k_angle, k_angle_rate = p[0], p[1], p[6], p[7]
        theta_index = model.coordinates.tethers[self.tether - 1].theta
        theta, theta_rate = x[theta_index], x[model.n_q + theta_index]
        return -mass * omega**2 * length * (k_angle * theta + k_angle_rate * theta_rate / omega)


def _reel_law(cls, defaults, family, system, inputs, profile, weights, limits) -> RuppTensionLaw:
    model = model_of(system)
    reels = [f"tension_{j}" for j in model.tension_tethers]
    if not reels:
        raise InputError("system", f"{family} drives a reel: the system has no tether with length_control = 'tension'")
    names = list(checks.names(inputs, "inputs", model.input_names, what="input"))
    if len(names) != 1 or names[0] not in reels:
        raise InputError("inputs", f"{family} drives one reel tension, one of {reels} (got {names})")
    tether = model.tension_tethers[reels.index(names[0])]
    spec = model.system.tethers[tether - 1]
    checked_profile(profile, spec.length)
    limits = checked_limits(limits)
    limits.check(family, ("bounds",))
    (low,), (high,) = limits.input_bounds(names)
    gains = merged_weights(defaults, weights)
    omega = model.system.orbit.mean_motion
    return cls(tether, profile, spec.length, effective_mass(model, tether), omega, gains, float(low), float(high))


def rupp(
    system: TetheredSystem | Model,
    inputs: Sequence[str],
    *,
    profile: LengthProfile | None = None,
    weights: Mapping[str, float] | None = None,
    limits: Limits | None = None,
) -> RuppTensionLaw:
    """Rupp's length/rate law on one reel, following a length profile (module docstring).

    Parameters
    ----------
    system
        The system, or its model.
    inputs
        One reel tension, ``["tension_j"]``, of a tension-controlled tether.
    profile
        The commanded length l_c(t) (e.g. PaperEq32, or ``solution.profile()`` of an optimal
        deployment).
    weights
        Gains over :data:`RUPP_GAINS`: ``k_length``, ``k_rate`` (dimensionless).
    limits
        Only ``bounds`` (the tension is clipped) [N]; default: >= 0.

    Returns
    -------
    RuppTensionLaw
        A continuous controller returning the absolute reel tension [N].

    Raises
    ------
    InputError
        Not exactly one reel tension, no profile or one a system file would refuse
        (``profile.final_length``, ...), a limit it cannot hold, or a bad gain.
    """
    return _reel_law(RuppTensionLaw, RUPP_GAINS, "rupp", system, inputs, profile, weights, limits)


def libration_feedback(
    system: TetheredSystem | Model,
    inputs: Sequence[str],
    *,
    profile: LengthProfile | None = None,
    weights: Mapping[str, float] | None = None,
    limits: Limits | None = None,
) -> LibrationTensionLaw:
    """Rupp's law with in-plane libration feedback on one reel (module docstring).

    Parameters
    ----------
    system
        The system, or its model.
    inputs
        One reel tension, ``["tension_j"]``, of a tension-controlled tether.
    profile
        The commanded length l_c(t).
    weights
        Gains over :data:`LIBRATION_GAINS`: ``k_length``, ``k_rate``, ``k_angle``, ``k_angle_rate``
        (dimensionless).
    limits
        Only ``bounds`` [N]; default: >= 0.

    Returns
    -------
    LibrationTensionLaw
        A continuous controller returning the absolute reel tension [N].

    Raises
    ------
    InputError
        Not exactly one reel tension, no profile or one a system file would refuse
        (``profile.final_length``, ...), a limit it cannot hold, or a bad gain.
    """
    return _reel_law(LibrationTensionLaw, LIBRATION_GAINS, "libration_feedback", system, inputs, profile, weights, limits)
