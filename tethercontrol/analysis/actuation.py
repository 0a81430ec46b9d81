"""A state feedback closed through its actuators' lags (docs/sensors.md, "Actuators").

Each :class:`~tethercontrol.system.actuator_declarations.Actuator` is a linear element from a
commanded input u_c to the force u the plant sees, xi' = F xi + G du_c, du = H xi
(``actuator_states.element``: a lag, a second-order element for an acceleration limit, the
first-order Pade state of a latency, e^(-s L) ~ (1 - s L / 2) / (1 + s L / 2), whose phase lag
2 atan(w L / 2) is the delay's w L to 2 % up to w L = 0.5 and to 7.3 % at w L = 1). Around the
Eq. (31) model dx' = A dx + B du with a feedback du_c = -K dx designed without them (deviations from
the operating point), the loop is

    d/dt [dx; xi] = [[A - B_d K_d, B_l H], [-G K_l, F]] [dx; xi]

(subscript l: the lagged inputs' columns of B and rows of K; d: the others), i.e. the model with
actuator states (``actuator_states.augmented``) under the gain [K, 0]. Rate limits and impulse bits
are left out. ``actuated_loop(lin, K, actuators)`` gives its eigenvalues beside those of A - B K, and
every design pole faster than the bandwidth of an actuator the design commands. Units: s, rad/s, SI
states.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tethercontrol.analysis.actuator_states import augmented
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.errors import InputError
from tethercontrol.system.actuator_declarations import Actuator, checked_actuators


@dataclass(frozen=True)
class ActuatorCheck:
    """A design's poles with and without its actuators' lags (:func:`actuated_loop`).

    Attributes
    ----------
    actuators : tuple of Actuator
        The actuators on the inputs the design commands.
    design_poles, poles : numpy.ndarray
        Eigenvalues [1/s] of A - B K, and of the loop through the lags (one more per actuator, and one
        more for each acceleration limit and each latency).
    orbital_rate : float
        Omega_c [rad/s], the scale of the tables.
    beyond : tuple of (str, float, complex)
        (input, bandwidth [rad/s], the fastest design pole [1/s]) for each actuator slower than the
        design's fastest pole (|lambda| above its bandwidth): the design asks more than it can follow.
    """

    actuators: tuple[Actuator, ...]
    design_poles: np.ndarray
    poles: np.ndarray
    orbital_rate: float
    beyond: tuple[tuple[str, float, complex], ...]

    @property
    def largest_real_part(self) -> tuple[float, float]:
        """max Re(lambda) [1/s] of the design's closed loop and of the loop through the lags."""
        return float(self.design_poles.real.max()), float(self.poles.real.max())

    @property
    def stable(self) -> bool:
        """The loop through the lags has every pole in the open left half-plane."""
        return self.largest_real_part[1] < 0.0

    def summary(self) -> str:
        """One line per actuator slower than the design, then the loop's stability, for people."""
        omega = self.orbital_rate
        lines = [
            f"the design's fastest pole {abs(pole):.4g} 1/s ({abs(pole) / omega:.4g} Omega) is beyond the "
            f"{name} actuator's bandwidth {bandwidth:.4g} rad/s"
            for name, bandwidth, pole in self.beyond
        ]
        design, lagged = self.largest_real_part
        verdict = "stable" if self.stable else "UNSTABLE"
        lines.append(
            f"closed through the actuators' lags the loop is {verdict}: largest real part {lagged / omega:.4g} Omega "
            f"(the design's own {design / omega:.4g} Omega)"
        )
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready: ``actuators`` (input, bandwidth [rad/s], the acceleration limit [N/s^2] and latency [s]
        where set, ``beyond``: the design's fastest pole is faster), ``stable``, the largest real parts [1/s] and both pole lists as (real, imag) pairs [1/s]."""
        slow = {name for name, _, _ in self.beyond}
        design, lagged = self.largest_real_part
        return {
            "actuators": [_entry(a, a.input in slow) for a in self.actuators],
            "stable": self.stable,
            "largest_real_part": {"design": design, "with_actuators": lagged},
            "design_poles": [[float(p.real), float(p.imag)] for p in self.design_poles],
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
        }

    def to_dataframe(self):
        """One row per actuator (index ``input``): ``bandwidth`` [rad/s], the design's fastest pole
        magnitude ``fastest_pole`` [1/s] and whether it is ``beyond`` the bandwidth."""
        import pandas as pd

        fastest = float(np.abs(self.design_poles).max())
        slow = {name for name, _, _ in self.beyond}
        rows = [(a.input, a.bandwidth, fastest, a.input in slow) for a in self.actuators]
        return pd.DataFrame(rows, columns=["input", "bandwidth", "fastest_pole", "beyond"]).set_index("input")

    def plot(self):
        """The poles in the complex plane [1/s, symmetric-log axes], without and with the lags, and
        each actuator's bandwidth as a circle's crossing of the real axis."""
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.5, 5.0))
        ax.plot(self.design_poles.real, self.design_poles.imag, "o", mfc="none", label="design (A - B K)")
        ax.plot(self.poles.real, self.poles.imag, "x", label="through the actuators' lags")
        for actuator in self.actuators:
            ax.axvline(-actuator.bandwidth, ls=":", lw=0.8, color="0.4")
        ax.set_xscale("symlog", linthresh=self.orbital_rate)
        ax.set_yscale("symlog", linthresh=self.orbital_rate)
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel("Re(lambda) [1/s]  (dotted: -bandwidth of each actuator)")
        ax.set_ylabel("Im(lambda) [1/s]")
        ax.legend(loc="best")
        fig.tight_layout()
        return fig


def _entry(actuator: Actuator, beyond: bool) -> dict:
    """An actuator as JSON: input, bandwidth [rad/s], the acceleration limit [N/s^2] and latency [s]
    where it has them (the ones the check includes), and ``beyond``."""
    entry: dict = {"input": actuator.input, "bandwidth": actuator.bandwidth}
    if actuator.acceleration_limit is not None:
        entry["acceleration_limit"] = actuator.acceleration_limit
    if actuator.latency > 0.0:
        entry["latency"] = actuator.latency
    return entry | {"beyond": beyond}


def actuated_loop(lin: LinearModel, gain: np.ndarray, actuators: Sequence[Actuator]) -> ActuatorCheck:
    """The loop du_c = -K dx closed through the lags of ``actuators`` (module docstring).

    Parameters
    ----------
    lin
        The linear model the gain was designed on (its inputs are the gain's rows).
    gain
        K, inputs x states [N per state unit] (``LQRDesign.K``, a continuous design).
    actuators
        The actuators; those on inputs ``lin`` does not have are an InputError naming
        ``actuators[k].input``, and two on one input an InputError.

    Returns
    -------
    ActuatorCheck
        The poles with and without the lags, and the actuators the design outruns.
    """
    gain = np.asarray(gain, float)
    n, m = lin.A.shape[0], lin.B.shape[1]
    if gain.shape != (m, n):
        raise InputError("gain", f"must be inputs x states, {m} x {n} for this model (got {gain.shape})")
    chosen = checked_actuators(actuators, lin.input_names, "design")
    a_a, b_a = augmented(lin, chosen)
    closed = a_a - b_a @ np.hstack([gain, np.zeros((m, a_a.shape[0] - n))])  # the actuator states unread
    design_poles = np.linalg.eigvals(lin.A - lin.B @ gain)
    fastest = design_poles[np.argmax(np.abs(design_poles))]
    beyond = tuple((a.input, a.bandwidth, complex(fastest)) for a in chosen if abs(fastest) > a.bandwidth)
    return ActuatorCheck(tuple(chosen), design_poles, np.linalg.eigvals(closed), lin.orbital_rate, beyond)
