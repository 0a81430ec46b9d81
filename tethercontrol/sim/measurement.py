"""The readings a :class:`~tethercontrol.sim.contract.MeasuredController` is given: each sensor's
output h(x, u, t) of the model (``analysis.sensors.output_model``) plus its bias and white noise of
its standard deviation, read ``latency`` s before the sample that uses it.

The noise comes from one numpy Generator per run, seeded by ``tc.simulate(..., seed=)``, drawn once
per reading instant for all sensors in their order, so a run is reproduced by its seed. Readings are
taken at the samples and, for sensors with a latency, at every sample time minus that latency (the
simulator restarts the integrator there); a sample earlier than a latency after t = 0 gets the
reading at t = 0 (the plant at rest in its initial state before the run).
"""

from __future__ import annotations

import numpy as np

from tethercontrol.analysis.sensors import output_model
from tethercontrol.model.plant import Model


class Readings:
    """The sensors of one run: reads them (:meth:`read`) and gives each sample its delayed readings
    (:meth:`at_sample`); ``history`` holds (t, y) of every reading, noise included."""

    def __init__(self, model: Model, sensors: tuple, seed: int, damping: float):
        self.sensors = tuple(sensors)
        self.sensor_names = tuple(s.name for s in self.sensors)
        self._h = output_model(model, self.sensors, jacobians=False)
        self._bias = np.array([s.bias for s in self.sensors])
        self._sigma = np.array([s.noise for s in self.sensors])
        self._latency = np.array([s.latency for s in self.sensors])
        self._damping = damping
        self._rng = np.random.default_rng(seed)
        self._taken: dict[float, np.ndarray] = {}
        self.history: list[tuple[float, np.ndarray]] = []

    def instants(self, samples: np.ndarray) -> np.ndarray:
        """The times [s] readings are taken for the sample times ``samples``: each sample minus each
        latency, where that is after t = 0 (t = 0 itself is always read)."""
        delayed = (samples[:, None] - self._latency[None, :]).ravel()
        return np.unique(np.concatenate([[0.0], samples, delayed[delayed > 0.0]]))

    def read(self, t: float, x: np.ndarray, u: np.ndarray) -> None:
        """Take the readings at time ``t`` [s] of state ``x`` under the applied inputs ``u`` [N]."""
        y = np.array(self._h(x, u, t, self._damping)).ravel()
        y = y + self._bias + self._sigma * self._rng.standard_normal(y.size)
        self._taken[float(t)] = y
        self.history.append((float(t), y))

    def at_sample(self, t: float) -> np.ndarray:
        """Sensor i's reading taken latency_i before ``t`` (at t = 0 where that is earlier)."""
        return np.array([self._taken[max(0.0, float(t) - lag)][i] for i, lag in enumerate(self._latency)])
