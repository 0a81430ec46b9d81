"""What a planner returns: :class:`DeploymentSolution` (the profile at the knots and the OCP model's
prediction, with ``profile()`` to replay it, ``to_dict``, ``to_dataframe``, ``plot``; the transfer's
``TransferSolution`` extends it) and :class:`PlanningError`, the one error of an OCP that IPOPT
did not solve, raised by both planners with the best iterate as ``last``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tethercontrol.errors import SolverError
from tethercontrol.system.profiles import TabulatedProfile

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class PlanningError(SolverError):
    """An OCP that IPOPT did not solve (deployment or transfer); ``last`` holds, as a DeploymentSolution, its feasible iterate
    of least objective (the last iterate if none is feasible)."""

    def __init__(self, message: str, last: DeploymentSolution):
        super().__init__(message)
        self.last = last


DeploymentError = PlanningError  # its name before the transfer OCP shared it (tc.controllers.DeploymentError)


@dataclass
class DeploymentSolution:
    """The optimal profile and the OCP model's prediction (:func:`optimal_deployment`).

    Attributes
    ----------
    times : numpy.ndarray
        The control knots [s].
    length, rate : numpy.ndarray
        Unstretched length [m] and rate [m/s] of the deployed tether at the knots.
    acceleration : numpy.ndarray
        l'' on each interval [m/s^2].
    states : numpy.ndarray
        The OCP model's predicted trajectory, rows: knots, columns ``state_names`` [SI].
    state_names : tuple of str
        Names of the OCP model's states.
    sample_times : numpy.ndarray
        Times of the tension samples [s].
    tensions : numpy.ndarray
        Predicted tensions [N], rows: samples, columns ``tension_names``.
    tension_names : tuple of str
        ``tension_j_<deployer end>`` (the reel force of every tether), or with ``flexible``
        ``tension_j_lower`` and ``tension_j_upper`` of every tether.
    status : str
        IPOPT's return status (``Solve_Succeeded``, ``Solved_To_Acceptable_Level``, ...).
    iterations : int
        IPOPT iterations.
    solve_time : float
        Wall time of the build and solve [s].
    """

    times: np.ndarray
    length: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    states: np.ndarray
    state_names: tuple[str, ...]
    sample_times: np.ndarray
    tensions: np.ndarray
    tension_names: tuple[str, ...]
    status: str
    iterations: int
    solve_time: float

    @property
    def duration(self) -> float:
        """The deployment time T [s] (shorter than asked with ``free_final_time``)."""
        return float(self.times[-1] - self.times[0])

    def profile(self) -> TabulatedProfile:
        """The optimal l(t) as a tabulated profile: lengths and rates at the knots, replayed as the
        C1 cubic Hermite interpolant, which is the exact piecewise quadratic."""
        return TabulatedProfile(tuple(self.times), tuple(self.length), "optimal_deployment", rates=tuple(self.rate))

    def predicted(self, name: str) -> np.ndarray:
        """One predicted state at the knots, by name (e.g. ``theta_2``, ``length_2_dot``)."""
        return self.states[:, self.state_names.index(name)]

    def knot_tensions(self) -> np.ndarray:
        """Predicted tensions at the knots (rows; columns ``tension_names``) [N]."""
        per = (len(self.sample_times) - 1) // (len(self.times) - 1)
        return self.tensions[::per]

    def columns(self) -> dict[str, np.ndarray]:
        """At the knots: ``t`` [s], ``length`` [m], ``rate`` [m/s], ``acceleration`` [m/s^2] (of the
        interval that starts there; 0 at the end), ``predicted_<name>`` for every libration angle and
        its rate [rad, rad/s], and ``predicted_<tension name>`` [N]."""
        data = {"t": self.times, "length": self.length, "rate": self.rate, "acceleration": np.append(self.acceleration, 0.0)}
        for name in self.state_names:
            if name.split("_")[0] in ("theta", "phi"):
                data[f"predicted_{name}"] = self.predicted(name)
        for name, column in zip(self.tension_names, self.knot_tensions().T, strict=True):
            data[f"predicted_{name}"] = column
        return data

    def to_dataframe(self):
        """:meth:`columns` as a pandas DataFrame, one row per knot."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def to_dict(self) -> dict:
        """JSON-ready: the solve (``status``, ``iterations``, ``solve_time`` [s], ``duration`` [s]),
        ``columns`` at the knots (:meth:`columns`), and the predicted trajectory (``state_names``,
        ``states`` per knot) and tensions (``tension_names``, ``sample_times`` [s], ``tensions`` [N])."""
        return {
            "status": self.status,
            "iterations": self.iterations,
            "solve_time": self.solve_time,
            "duration": self.duration,
            "columns": {name: values.tolist() for name, values in self.columns().items()},
            "state_names": list(self.state_names),
            "states": self.states.tolist(),
            "tension_names": list(self.tension_names),
            "sample_times": self.sample_times.tolist(),
            "tensions": self.tensions.tolist(),
        }

    def plot(self, title: str = ""):
        """A matplotlib Figure: length [km] and rate [m/s] of the deployed tether, predicted tensions
        [N] and predicted in-plane librations [deg] against time [s]."""
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
        axes[0].plot(self.times, self.length / 1e3, lw=0.9)
        axes[0].set_ylabel("length [km]")
        axes[1].plot(self.times, self.rate, lw=0.9)
        axes[1].set_ylabel("rate [m/s]")
        for name, column in zip(self.tension_names, self.tensions.T, strict=True):
            axes[2].plot(self.sample_times, column, lw=0.9, label=name)
        axes[2].set_ylabel("tension [N]")
        for name in self.state_names:
            if name.startswith("theta_") and not name.endswith("_dot"):
                axes[3].plot(self.times, np.degrees(self.predicted(name)), lw=0.9, label=name)
        axes[3].set_ylabel("theta [deg]")
        for ax in axes:
            ax.grid(alpha=0.3)
        for ax in axes[2:]:
            ax.legend(fontsize=7, loc="upper right", ncol=3)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(title or f"optimal deployment: {self.status}")
        fig.tight_layout()
        return fig


def solved(solution: DeploymentSolution) -> DeploymentSolution:
    """``solution``, or PlanningError (with it as ``last``) if IPOPT did not solve the problem."""
    if solution.status not in SUCCESS:
        raise PlanningError(f"IPOPT did not converge: {solution.status} after {solution.iterations} iterations", solution)
    return solution
