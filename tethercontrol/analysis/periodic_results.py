"""The results of the periodic-orbit solver (``analysis/periodic.py``): :class:`PeriodicOrbit` (one
periodic solution on an elliptic orbit: its state at perigee, its residual, its time histories
over one period), :class:`Branch` and :class:`BranchPoint` (the continuation in the eccentricity,
with its folds and the stability of each point), and :class:`PeriodicOrbitError` (the branch ends
before the requested eccentricity; it keeps what was computed). Residuals are the solver's weighted
measure: angles in rad, lengths and modal amplitudes as fractions of their tether's length, rates
per radian of mean anomaly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.flowmap import FlowMap
from tethercontrol.errors import SolverError
from tethercontrol.model.plant import Model
from tethercontrol.system.definition import TetheredSystem

if TYPE_CHECKING:
    from tethercontrol.analysis.periodic import Family


class TableColumns:
    """A table's columns seen as a result (``.t`` and ``[name]``), for the time-history plots."""

    def __init__(self, frame):
        self.frame = frame
        self.t = frame["t"].to_numpy()

    def __getitem__(self, name: str) -> np.ndarray:
        return self.frame[name].to_numpy()


def error_norm(g: np.ndarray, weights: np.ndarray) -> float:
    return float(np.max(np.abs(g) * weights, initial=0.0))


class PeriodicOrbitError(SolverError):
    """The branch from the circular-orbit equilibrium ends (a fold) or the solver fails before the
    requested eccentricity; ``eccentricity`` is where, ``branch`` what was computed up to there."""

    def __init__(self, message: str, eccentricity: float, branch: Branch):
        super().__init__(message)
        self.eccentricity = eccentricity
        self.branch = branch


@dataclass(frozen=True)
class BranchPoint:
    """A periodic solution on the branch: ``state`` x(0) = [q; q'], SI, at ``eccentricity``, its
    ``monodromy`` dx(T)/dx(0) where computed (else None) and the ``corrections`` it took."""

    eccentricity: float
    state: np.ndarray
    monodromy: np.ndarray | None
    corrections: int

    @property
    def max_modulus(self) -> float | None:
        """The largest Floquet multiplier modulus |mu| (dimensionless), None without a monodromy."""
        return None if self.monodromy is None else float(np.abs(np.linalg.eigvals(self.monodromy)).max())

    def as_dict(self) -> dict:
        """JSON-ready: ``eccentricity``, ``corrections`` (Newton steps), ``max_modulus`` (None
        where no monodromy was computed) and ``state``, x(0) = [q; q'] in SI units, as a list."""
        return {
            "eccentricity": float(self.eccentricity),
            "corrections": int(self.corrections),
            "max_modulus": self.max_modulus,
            "state": np.asarray(self.state, float).tolist(),
        }


@dataclass
class Branch:
    """The continuation from the equilibrium (e = 0): ``points`` in arclength order, the ``folds``
    (eccentricities where the branch turned back) and ``end``, why the continuation stopped."""

    system: TetheredSystem
    points: list[BranchPoint] = field(default_factory=list)
    folds: list[float] = field(default_factory=list)
    end: str = ""
    family: Family | None = field(default=None, repr=False)

    @property
    def eccentricities(self) -> np.ndarray:
        return np.array([p.eccentricity for p in self.points])

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of x = [q; q'] of every point's ``state`` (empty for a branch without its family)."""
        return () if self.family is None else self.family.reference.state_names

    def to_dict(self) -> dict:
        """JSON-ready: ``system`` (name), ``end`` (why the continuation stopped), ``folds``
        (eccentricities), ``state_names`` and ``points`` (:meth:`BranchPoint.as_dict`, arclength order)."""
        return {
            "system": self.system.name,
            "end": self.end,
            "folds": [float(e) for e in self.folds],
            "state_names": list(self.state_names),
            "points": [p.as_dict() for p in self.points],
        }

    def to_dataframe(self):
        """One row per point in arclength order: ``eccentricity``, ``corrections``, ``max_modulus``
        (|mu|, dimensionless; NaN where no monodromy was computed) and x(0) by state name [SI]."""
        import pandas as pd

        frame = pd.DataFrame(
            {
                "eccentricity": self.eccentricities,
                "corrections": [p.corrections for p in self.points],
                "max_modulus": [np.nan if modulus is None else modulus for modulus in (p.max_modulus for p in self.points)],
            }
        )
        if self.state_names and self.points:
            states = pd.DataFrame(np.array([p.state for p in self.points]), columns=list(self.state_names))
            frame = pd.concat([frame, states], axis=1)
        return frame

    def plot(self):
        """A matplotlib Figure, the stability chart: max |mu| against the eccentricity (points with
        a monodromy), |mu| = 1 dashed and the folds marked."""
        from tethercontrol.analysis.plotting import stability_chart

        frame = self.to_dataframe()
        return stability_chart(frame["eccentricity"], frame["max_modulus"], self.folds, f"{self.system.name}: {self.end}")

    def orbit(self, index: int) -> PeriodicOrbit:
        """The periodic solution of point ``index`` (its monodromy must have been computed)."""
        point = self.points[index]
        if point.monodromy is None:
            raise ValueError(f"branch point {index} (e = {point.eccentricity:g}): no monodromy; continue with monodromy=True")
        family = self.family
        flow = family.flow(point.eccentricity)
        y = flow.to_scaled(point.state)
        residual = error_norm(flow.end(y)[family.plane] - y[family.plane], family.weights())
        return PeriodicOrbit(flow.model, point.state, point.monodromy, family.inputs, family.damping, residual, self, flow)


@dataclass
class PeriodicOrbit:
    """The periodic solution of ``model`` with the orbit's period: ``state`` x(0) = [q; q'], SI, at
    t = 0, ``monodromy`` dx(T)/dx(0) [SI], the constant ``inputs`` and Rayleigh coefficient
    ``damping_coefficient`` [s] it holds for, the shooting ``residual`` (module docstring) and the
    ``branch`` it was continued along."""

    model: Model
    state: np.ndarray
    monodromy: np.ndarray
    inputs: np.ndarray
    damping_coefficient: float
    residual: float
    branch: Branch
    flow: FlowMap = field(repr=False)

    @property
    def eccentricity(self) -> float:
        return self.model.system.orbit.eccentricity

    @property
    def period(self) -> float:
        """T = 2 pi / n [s]."""
        return self.flow.period

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.model.state_names

    @property
    def q(self) -> dict[str, float]:
        return dict(zip(self.model.coordinate_names, self.state[: self.model.n_q].tolist(), strict=True))

    @property
    def qdot(self) -> dict[str, float]:
        return dict(zip(self.model.coordinates.velocity_names, self.state[self.model.n_q :].tolist(), strict=True))

    def trajectory(self, samples: int = 2001) -> tuple[np.ndarray, np.ndarray]:
        """(t [s], x [SI], one row per time): the solution at ``samples`` equally spaced times over
        one period, from t = 0 to T inclusive."""
        taus = np.linspace(0.0, 2.0 * math.pi, samples)
        y0 = self.flow.to_scaled(self.state)
        states = np.vstack([y0, self.flow.states(y0, taus[1:])])
        return taus / self.flow.rate, states * self.flow.scale

    def to_dict(self) -> dict:
        """JSON-ready: ``system`` (name), ``eccentricity``, ``period`` [s], ``residual`` (module
        docstring), ``damping_coefficient`` [s], the constant ``inputs`` by name [N], ``state``
        x(0) by name [SI], ``state_names`` and ``monodromy`` dx(T)/dx(0) [SI] (rows, in that order)."""
        return {
            "system": self.model.system.name,
            "eccentricity": float(self.eccentricity),
            "period": float(self.period),
            "residual": float(self.residual),
            "damping_coefficient": float(self.damping_coefficient),
            "inputs": dict(zip(self.model.input_names, np.asarray(self.inputs, float).tolist(), strict=True)),
            "state": dict(zip(self.state_names, self.state.tolist(), strict=True)),
            "state_names": list(self.state_names),
            "monodromy": np.asarray(self.monodromy, float).tolist(),
        }

    def to_dataframe(self, samples: int = 201):
        """The solution over one period (:meth:`trajectory`): column ``t`` [s] and one column per
        state name [SI: rad, m, rad/s, m/s], one row per sample from t = 0 to T inclusive."""
        import pandas as pd

        t, states = self.trajectory(checks.integer(samples, "samples", 2))
        return pd.concat([pd.DataFrame({"t": t}), pd.DataFrame(states, columns=list(self.state_names))], axis=1)

    def plot(self, samples: int = 201):
        """A matplotlib Figure: the in-plane and out-of-plane librations [deg] over one period [s]."""
        from tethercontrol.analysis.plotting import time_histories

        frame = self.to_dataframe(samples)
        n = self.model.system.n_tethers
        panels = [[f"{angle}_{j}" for j in range(1, n + 1)] for angle in ("theta", "phi")]
        title = f"{self.model.system.name}: periodic solution, e = {self.eccentricity:g}"
        return time_histories({"periodic": TableColumns(frame)}, panels, title)
