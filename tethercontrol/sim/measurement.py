"""The readings a :class:`~tethercontrol.sim.contract.MeasuredController` is given: each sensor's
output h(x, u, t) of the model (``analysis.sensors.output_model``) plus its bias and white noise of
its standard deviation (``Sensor.deviation``), rounded to its ``quantization``, read ``latency`` s
before the sample that uses it. A sensor's bias walks (``bias_walk``): at each reading instant it
has moved by bias_walk sqrt(dt) N(0, 1) since the run's previous one, dt apart.

The noise comes from one numpy Generator per run, seeded by ``tc.simulate(..., seed=)``, drawn once
per reading instant for all sensors in their order, so a run is reproduced by its seed; the bias
walks from a second one (seeded by [seed, 1]), so that a walk leaves the white noise as it was. Readings are
taken at the samples and, for sensors with a latency, at every sample time minus that latency (the
simulator restarts the integrator there); a sample earlier than a latency after t = 0 gets the
reading at t = 0 (the plant at rest in its initial state before the run).

A sensor with a ``sample_period`` P of its own is read at j P - L and each sample gets its newest
reading (``sim.reading_pattern``: for P = m T the samples k = 0, m, 2m, ..., each read L before); the
samples between its fresh ones are given its last reading again, unchanged (a sensor's output
register, held). Which samples get a fresh reading is thus fixed by the periods, the same in every
run. The noise is still drawn at every reading instant for every sensor, so adding a period does not
shift the other sensors' noise.
"""

from __future__ import annotations

import numpy as np

from tethercontrol.analysis.sensors import output_model
from tethercontrol.model.plant import Model
from tethercontrol.sim.reading_pattern import ReadingPattern


def _model_output(model: Model, sensors: tuple, damping: float):
    """(x, u, t) -> the sensors' h of ``model`` at x = [q; qdot] (Rayleigh coefficient ``damping`` [s])."""
    h = output_model(model, sensors, jacobians=False)

    def output(x, u, t):
        return h(x, u, t, damping)

    return output


class Readings:
    """The sensors of one run: reads them (:meth:`read`) and gives each sample its delayed readings
    (:meth:`at_sample`); ``history`` holds (t, y) of every reading, noise included."""

    def __init__(self, model: Model, sensors: tuple, seed: int, damping: float, sample_time: float = 1.0, output=None):
        """``output(x, u, t)`` -> the sensors' exact values (one per sensor, SI) at the simulator's state
        x: by default the model's h at x = [q; qdot] (``analysis.sensors.output_model``, with the
        Rayleigh coefficient ``damping`` [s]); another model's state needs its own (the bead model's,
        ``truth.sensing``)."""
        self.sensors = tuple(sensors)
        self._pattern = ReadingPattern.of(self.sensors, sample_time, "controller.sensors")
        self.sensor_names = tuple(s.name for s in self.sensors)
        self._output = output or _model_output(model, self.sensors, damping)
        self._bias = np.array([s.bias for s in self.sensors])
        self._sigma = np.array([s.deviation(sample_time) for s in self.sensors])
        self._walk = np.array([s.bias_walk for s in self.sensors])
        self._step = np.array([s.quantization for s in self.sensors])
        self._rounded = self._step > 0.0  # the quantized sensors
        self._walked = np.random.default_rng([seed, 1]) if self._walk.any() else None
        self._last = 0.0  # the latest reading instant [s]
        self._latency = np.array([s.latency for s in self.sensors])
        self._rng = np.random.default_rng(seed)
        self._taken: dict[float, np.ndarray] = {}
        self._index: dict[float, int] = {}
        self._source = np.zeros((0, len(self.sensors)))  # per sample, the instant each sensor's reading was taken [s]
        self._due: dict[float, np.ndarray] = {}
        self.history: list[tuple[float, np.ndarray]] = []

    def instants(self, samples: np.ndarray) -> np.ndarray:
        """The times [s] readings are taken for the sample times ``samples``: each sample and, for each
        sensor, each of its fresh samples (module docstring) minus the reading's age, where that is
        after t = 0 (t = 0 itself is always read)."""
        samples = np.asarray(samples, float)
        self._index = {float(t): k for k, t in enumerate(samples)}
        self._source = np.zeros((samples.size, len(self.sensors)))
        due: dict[float, np.ndarray] = {}
        for k, t in enumerate(samples):
            fresh, ages = self._pattern.at(k)
            self._source[k] = np.where(fresh, np.maximum(0.0, t - ages), self._source[k - 1] if k else 0.0)
            for i in np.flatnonzero(fresh):
                due.setdefault(float(self._source[k, i]), np.zeros(len(self.sensors), bool))[i] = True
        self._due = due
        return np.unique(np.concatenate([[0.0], samples, [t for t in due if t > 0.0]]))

    def read(self, t: float, x: np.ndarray, u: np.ndarray) -> None:
        """Take the readings at time ``t`` [s] of state ``x`` under the applied inputs ``u`` [N]."""
        y = np.array(self._output(x, u, t), float).ravel()
        if self._walked is not None:  # readings come in time order; t = 0 is read first
            self._bias = self._bias + self._walk * np.sqrt(t - self._last) * self._walked.standard_normal(y.size)
            self._last = float(t)
        y = y + self._bias + self._sigma * self._rng.standard_normal(y.size)
        rounded, step = self._rounded, self._step[self._rounded]
        y[rounded] = step * np.round(y[rounded] / step)
        self._taken[float(t)] = y
        # history: the latest reading each sensor has taken (a sensor not due here keeps its last)
        due = self._due.get(float(t), np.zeros(y.size, bool)) if self._due else np.ones(y.size, bool)
        kept = np.where(due, y, self.history[-1][1]) if self.history else y
        self.history.append((float(t), kept))

    def at_sample(self, t: float) -> np.ndarray:
        """Sensor i's reading for the sample ``t``: its newest (module docstring; at t = 0 where that
        is earlier)."""
        k = self._index.get(float(t))
        if k is None:  # not one of the samples given to instants(): read latency_i before t
            return np.array([self._taken[max(0.0, float(t) - lag)][i] for i, lag in enumerate(self._latency)])
        return np.array([self._taken[float(taken)][i] for i, taken in enumerate(self._source[k])])
