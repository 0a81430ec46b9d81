"""Classic reel-tension laws for one tension-controlled tether (``length_control = "tension"``).

Both act on tether j's reel tension T_j [N] and follow a commanded length l_c(t) [m] given as a
length profile (``tethercontrol.profiles``), e.g. a retrieval from 20 km to 2 km by Eq. (32).
m* [kg] is the effective end mass, T_eq / (3 Omega^2 l) at the stationkeeping equilibrium, so that
T = 3 m* Omega^2 l_c is the gravity-gradient tension that holds the commanded length.

* :class:`RuppTensionLaw` — length and length-rate feedback in the form of Rupp's law
  (C. C. Rupp, "A tether tension control law for tethered subsatellites deployed along local
  vertical", NASA TM X-64963, 1975; also Rupp & Kissel, 1976):
  T = m* Omega^2 [3 l_c + k_l (l - l_c) + k_r (l' - l_c')/Omega].
  Linearised about the vertical, the radial motion obeys dl'' + k_r Omega dl' + (k_l - 3) Omega^2
  dl = (libration coupling), so k_l > 3, k_r > 0 are needed; the defaults k_l = 4, k_r = 1.4 give a
  radial mode at Omega with 70 % damping. (These defaults are set here from that analysis, not
  quoted from the report.) Like all length-rate laws it cannot damp the libration: the Coriolis
  term -2 (l'/l)(Omega + theta') still pumps it during retrieval.
* :class:`LibrationTensionLaw` — adds in-plane libration feedback, the form used for retrieval by
  e.g. Vadali & Kim (J. Guidance 14(6), 1991) and Fujii & Ishijima (J. Guidance 12(2), 1989):
  T = Rupp - m* Omega^2 l [k_a theta + k_w theta'/Omega]. Easing the tension while the tether swings
  forward (theta' > 0) lets it pay out then and reels it in on the way back; through the Coriolis
  term -2 (l'/l)(Omega + theta') that removes libration energy. Defaults k_a = 0, k_w = 1 (ours, from the linear model of
  the 20 km retrieval system: the libration decay rate rises from 0.35 Omega_c under Rupp's law to
  0.41 Omega_c; larger k_w mixes libration and length modes; tests check the closed-loop eigenvalues).

The output is saturated to [floor, ceiling] (a tether can only pull).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol.model import Model
from tethercontrol.profiles import LengthProfile
from tethercontrol.simulate import ContinuousController, reference_equilibrium


def effective_mass(model: Model, tether: int) -> float:
    """m* = T_eq / (3 Omega^2 l) [kg] for tether ``tether`` (1-based) at the stationkeeping equilibrium."""
    _, eq = reference_equilibrium(model)
    omega = model.system.orbit.mean_motion
    return float(eq.tension[tether - 1] / (3.0 * omega**2 * model.system.tethers[tether - 1].length))


@dataclass
class RuppTensionLaw(ContinuousController):
    """T = m* Omega^2 [3 l_c + k_l (l - l_c) + k_r (l' - l_c')/Omega] on tether ``tether`` (see module)."""

    tether: int
    profile: LengthProfile
    initial_length: float
    effective_mass: float
    orbital_rate: float
    k_length: float = 4.0
    k_rate: float = 1.4
    floor: float = 1.0
    ceiling: float = np.inf

    @classmethod
    def for_model(cls, model: Model, tether: int, profile: LengthProfile, **gains) -> RuppTensionLaw:
        spec = model.system.tethers[tether - 1]
        if spec.length_control != "tension":
            raise ValueError(
                f"tethers[{tether}].length_control: must be 'tension' for a tension law (got {spec.length_control!r})"
            )
        return cls(tether, profile, spec.length, effective_mass(model, tether), model.system.orbit.mean_motion, **gains)

    def structure(self) -> tuple:
        return (type(self).__name__, self.tether, repr(self.profile), self.initial_length)

    def parameters(self) -> np.ndarray:
        return np.array(
            [self.effective_mass, self.orbital_rate, self.k_length, self.k_rate, self.floor, self.ceiling, *self._extra()]
        )

    def _extra(self) -> list[float]:
        return []

    def _extra_terms(self, model: Model, x: ca.SX, p: ca.SX, length: ca.SX) -> ca.SX:
        return ca.SX(0.0)

    def commanded(self, t: ca.SX) -> tuple[ca.SX, ca.SX]:
        length = self.profile.expression(t, self.initial_length)
        return length, ca.jacobian(length, t)

    def law(self, model: Model, x: ca.SX, t: ca.SX, p: ca.SX) -> ca.SX:
        mass, omega, k_length, k_rate, floor, ceiling = (p[k] for k in range(6))
        sl = model.coordinates.tethers[self.tether - 1]
        length, rate = x[sl.length], x[model.n_q + sl.length]
        command, command_rate = self.commanded(t)
        tension = mass * omega**2 * (3.0 * command + k_length * (length - command) + k_rate * (rate - command_rate) / omega)
        tension += self._extra_terms(model, x, p, length)
        tension = ca.fmin(ca.fmax(tension, floor), ceiling)
        full = ca.SX.zeros(model.n_u)
        index = model.input_names.index(f"tension_{self.tether}")
        nominal = _nominal_tension(model, self.tether)
        full[index] = tension - nominal  # the simulator adds the nominal reel tension itself
        return full


@dataclass
class LibrationTensionLaw(RuppTensionLaw):
    """Rupp's law minus in-plane libration feedback m* Omega^2 l [k_a theta + k_w theta'/Omega]."""

    k_angle: float = 0.0
    k_angle_rate: float = 1.0

    def _extra(self) -> list[float]:
        return [self.k_angle, self.k_angle_rate]

    def _extra_terms(self, model: Model, x: ca.SX, p: ca.SX, length: ca.SX) -> ca.SX:
        mass, omega, k_angle, k_angle_rate = p[0], p[1], p[6], p[7]
        theta_index = model.coordinates.tethers[self.tether - 1].theta
        theta, theta_rate = x[theta_index], x[model.n_q + theta_index]
        return -mass * omega**2 * length * (k_angle * theta + k_angle_rate * theta_rate / omega)


def _nominal_tension(model: Model, tether: int) -> float:
    _, eq = reference_equilibrium(model)
    return float(eq.inputs[model.input_names.index(f"tension_{tether}")])
