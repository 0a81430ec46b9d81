"""Output feedback for any sampled controller: a steady-state discrete Kalman filter in front of it.

Built from a sampled controller designed on ``lin``'s model (``lqr(..., sample_time=T)``, ``mpc``)::

    controller = tc.controllers.with_estimator(mpc_controller, lin, sensors, noise={...})

The result is a ``MeasuredController``: every T seconds (the wrapped controller's sample time, which
every sensor's ``sample_period`` must equal or leave unset) the simulator hands it the readings; it
corrects its prediction with them (filter gain K_f = P C^T (C P C^T + R)^-1, P the a-priori
covariance of the discrete Riccati equation on the zero-order-hold Eq. (31) model), lets the wrapped
controller compute its inputs from the estimate, and predicts the next sample's state with them.
Noise: R = diag(sigma_i^2), each reading's variance; the process noise is the LQG's acceleration
disturbance on every coordinate (``estimation.default_process_noise``, overridden by ``noise``),
integrated over the hold (Van Loan). Refused (InputError): a controller that is not sampled, a
sensor without noise or with another period or a latency, and sensors that do not see a mode that
is not asymptotically stable (naming ``sensors`` and the modes).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from tethercontrol import checks
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.analysis.sensors import Sensor, nominal_inputs, output_model, with_sensors
from tethercontrol.controllers.estimation import blind_modes, filter_sensors, process_noise, zero_order_hold
from tethercontrol.errors import InputError
from tethercontrol.sim.contract import MeasuredController, SampledController


@dataclass
class EstimatorDesign:
    """The discrete Kalman filter of :func:`with_estimator` (``controller.design``).

    Attributes
    ----------
    lin : LinearModel
        The model on the wrapped controller's inputs with the sensors as outputs (C, D, names).
    sensors : tuple of Sensor
        The sensors, in the rows of C.
    A_d, B_d : numpy.ndarray
        The zero-order-hold model over one sample.
    Q_d, R_d : numpy.ndarray
        Process-noise covariance over one sample [SI^2] and each reading's variance [unit^2].
    P : numpy.ndarray
        The a-priori (predicted) error covariance of the steady-state filter [SI^2].
    K_f : numpy.ndarray
        The filter (correction) gain, states x sensors.
    sample_time : float
        [s].
    y0 : numpy.ndarray
        The readings at the operating point (noise- and bias-free) [SI].
    """

    lin: LinearModel
    sensors: tuple[Sensor, ...]
    A_d: np.ndarray
    B_d: np.ndarray
    Q_d: np.ndarray
    R_d: np.ndarray
    P: np.ndarray
    K_f: np.ndarray
    sample_time: float
    y0: np.ndarray

    def error_matrix(self) -> np.ndarray:
        """The estimation error from one prediction to the next, e-_k+1 = A_d (I - K_f C) e-_k (stable:
        spectral radius < 1)."""
        return self.A_d @ (np.eye(self.A_d.shape[0]) - self.K_f @ self.lin.C)

    def to_dict(self) -> dict:
        """JSON-ready: ``system``, ``state_names``, ``input_names``, ``sensor_names``, ``sample_time`` [s],
        ``gain`` (K_f rows by state) and the filter's spectral radius."""
        return {
            "system": self.lin.model.system.name,
            "state_names": list(self.lin.state_names),
            "input_names": list(self.lin.input_names),
            "sensor_names": [s.name for s in self.sensors],
            "sample_time": self.sample_time,
            "gain": self.K_f.tolist(),
            "spectral_radius": float(np.abs(np.linalg.eigvals(self.error_matrix())).max()),
        }

    def to_dataframe(self):
        """The filter gain K_f: one row per state (index ``state``), one column per sensor."""
        import pandas as pd

        frame = pd.DataFrame(self.K_f, index=list(self.lin.state_names), columns=[s.name for s in self.sensors])
        frame.index.name = "state"
        return frame


def _discrete_noise(a: np.ndarray, g: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """int_0^dt e^{A s} G W G^T e^{A^T s} ds (Van Loan's block exponential)."""
    n = a.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:], block[n:, n:] = -a, g @ w @ g.T, a.T
    exponential = scipy.linalg.expm(block * dt)
    phi = exponential[n:, n:].T
    return phi @ exponential[:n, n:]


def held_process_noise(measured: LinearModel, noise: Mapping[str, float] | None, sample_time: float) -> np.ndarray:
    """Q_d [SI^2]: the process noise (an acceleration on every coordinate, G = [0; I], intensity
    ``estimation.process_noise``) integrated over one hold of ``sample_time`` [s] on ``measured``'s A
    (Van Loan), symmetrised."""
    n = measured.model.n_q
    g = np.vstack([np.zeros((n, n)), np.eye(n)])
    q_d = _discrete_noise(measured.A, g, process_noise(measured, noise), sample_time)
    return 0.5 * (q_d + q_d.T)


def wrapped_sensors(
    controller: SampledController, lin: LinearModel, sensors: Sequence[Sensor]
) -> tuple[float, tuple[Sensor, ...], LinearModel]:
    """The checks of a filter in front of ``controller`` (module docstring; InputError naming the
    argument): (its sample time [s], the sensors, ``lin`` on the controller's inputs with the
    sensors as outputs)."""
    checks.instance(lin, "lin", LinearModel, "a LinearModel (tc.linearize)")
    checks.instance(controller, "controller", SampledController, "a SampledController (e.g. lqr(..., sample_time=T) or mpc(...))")
    if isinstance(controller, MeasuredController):
        raise InputError("controller", "already measures its sensors: wrap a controller that computes from the state")
    sample_time = checks.positive_number(controller.sample_time, "controller.sample_time")
    sensors = filter_sensors(sensors, sample_time)
    inputs = checks.names(controller.input_names, "controller.input_names", lin.input_names, what="input")
    measured = with_sensors(lin.select_inputs(list(inputs)), sensors)
    blind = blind_modes(measured)
    if blind:
        raise InputError("sensors", f"{[s.name for s in sensors]} do not see modes that are not asymptotically stable: {blind}")
    return sample_time, sensors, measured


def with_estimator(
    controller: SampledController,
    lin: LinearModel,
    sensors: Sequence[Sensor],
    *,
    noise: Mapping[str, float] | None = None,
) -> EstimatedController:
    """Wrap a sampled controller in a steady-state discrete Kalman filter (module docstring).

    Parameters
    ----------
    controller
        A ``SampledController`` designed on ``lin``'s model (its ``inputs`` among ``lin``'s).
    lin
        The linear model (``tc.linearize``); the filter estimates the deviation from its operating point.
    sensors
        ``tc.Sensor`` objects with noise > 0, sampled at the controller's sample time (or unset), no latency.
    noise
        Process-noise intensity by coordinate name [unit^2/s^3] (``estimation.default_process_noise``).

    Returns
    -------
    EstimatedController
        A ``MeasuredController`` for ``tc.simulate``; ``.design`` is the :class:`EstimatorDesign`,
        ``.controller`` the wrapped controller.
    """
    sample_time, sensors, measured = wrapped_sensors(controller, lin, sensors)
    a_d, b_d = zero_order_hold(measured.A, measured.B, sample_time)
    q_d = held_process_noise(measured, noise, sample_time)
    r_d = np.diag([s.noise**2 for s in sensors])
    p = scipy.linalg.solve_discrete_are(a_d.T, measured.C.T, q_d, r_d)
    gain = p @ measured.C.T @ np.linalg.inv(measured.C @ p @ measured.C.T + r_d)
    y0 = np.array(output_model(lin.model, sensors)(lin.state, nominal_inputs(lin), lin.t0, lin.damping_coefficient)[0]).ravel()
    design = EstimatorDesign(measured, sensors, a_d, b_d, q_d, r_d, p, gain, sample_time, y0)
    return EstimatedController(controller, design)


class EstimatedController(MeasuredController):
    """The wrapped controller fed with the filter's estimate (module docstring); ``estimate`` is the
    current x^ - x0 [SI]."""

    def __init__(self, controller: SampledController, design: EstimatorDesign):
        self.controller, self.design = controller, design
        self.input_names = tuple(controller.input_names)
        self.sample_time = design.sample_time
        self.sensors = design.sensors
        self.state_names = design.lin.state_names
        self._restart()

    def _restart(self) -> None:
        size = self.design.A_d.shape[0]
        self._predicted = np.zeros(size)
        self.estimate = np.zeros(size)
        self._held = np.zeros(len(self.input_names))  # du held since the last sample

    def take_events(self) -> list[tuple[float, str]]:
        return self.controller.take_events()

    def update(self, t: float, y: np.ndarray) -> np.ndarray:
        if t == 0.0:
            self._restart()
        design, lin = self.design, self.design.lin
        innovation = np.asarray(y, float) - design.y0 - lin.D @ self._held - lin.C @ self._predicted
        self.estimate = self._predicted + design.K_f @ innovation
        u = np.asarray(self.controller.compute(t, lin.state + self.estimate), float).ravel()
        self._held = u - lin.inputs
        self._predicted = design.A_d @ self.estimate + design.B_d @ self._held
        return u

    def state_estimate(self) -> np.ndarray:
        return self.design.lin.state + self.estimate
