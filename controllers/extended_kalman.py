"""Output feedback on the nonlinear model: an extended Kalman filter in front of any sampled controller.

Built like :func:`~tethercontrol.controllers.output_feedback.with_estimator`, from a sampled controller
designed on ``lin``'s model (``lqr(..., sample_time=T)``, ``mpc``)::

    controller = tc.controllers.with_ekf(sampled_controller, lin, sensors, noise={...})

The result is a ``MeasuredController``. Every T seconds (the wrapped controller's sample time) it

1. corrects its prediction x^- (x = [q; q'], model order, SI, orbital frame) and covariance P- with
   the readings y: the innovation y - h(x^-, u, t) with h the nonlinear sensor model
   (``analysis.sensors.output_model``) under the inputs u held until then, H = dh/dx at x^- (exact,
   CasADi), K = P- H^T (H P- H^T + R)^-1, x^ = x^- + K (y - h), P = (I - K H) P- (I - K H)^T + K R K^T
   (Joseph form);
2. lets the wrapped controller compute its inputs from x^;
3. predicts the next sample: x^- the nonlinear flow over the hold from x^ under those inputs
   (``analysis.flowmap.FlowMap``), P- = Phi P Phi^T + Q_d with Phi = dx(t + T)/dx(t), the flow's exact
   sensitivity integrated beside it.

Sensor rates and latencies, as in ``with_estimator`` (``sim.reading_pattern``): at sample k the
correction uses only the sensors with a fresh reading (for a period m T those whose m divides k; the
others' repeated readings are not used), and a reading d samples old is read through
h(x_k-d, u held before then, t - d T) on the state augmented with its D past values,
z = [x_k; ...; x_k-D]: Phi_z = [[Phi, 0], [I, 0]] shifts the past states, H has the sensor's row in
the block of its delay, and the correction updates the past states too (a fixed-lag smoother). An age d T - delta between samples reads the flow from
x_k-d over delta under the input held from sample k - d (its sensitivity times dh/dx in block d):
one more flow integration per such age and sample. Chosen over re-running the correction and re-prediction from the
delayed time ("measurement reprocessing"): one flow integration per sample instead of D + 1, and in
the linear case the same filter as ``with_estimator``'s. The augmented start is the pre-run
convention of the simulator (the plant at rest at its initial state): every past block x^-_0 with
covariance P-_0, fully correlated, so the readings of t < latency (taken at t = 0) are used too.

A sensor with a ``bias_walk`` s_b has its bias b as a state after the blocks, read as h + b, walking
over a hold by s_b^2 T (as ``with_estimator``'s; the prior of each is (BIAS_PRIOR sigma_i)^2, a bias
of up to ten readings' noise: the filter knows nothing of the declared ``bias``).

R and Q_d are ``with_estimator``'s: R = diag(sigma_i^2), Q_d the LQG's acceleration noise on every
coordinate integrated over the hold on the linear model (``output_feedback.held_process_noise``).
It starts from the operating point (or ``initial``) with P- = ``covariance``, by default diagonal with
the process noise's scales: (0.01 rad)^2 for angles, (1 m)^2 for lengths and modal amplitudes, those
times Omega_c^2 for their rates. Refused (InputError naming the argument): what ``with_estimator``
refuses, a bad ``initial`` or ``covariance``, a tolerance that is not a number > 0.
Measured numbers and the choice of the flow's sensitivities: docs/sensors.md, docs/decisions.md.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from tethercontrol import checks
from tethercontrol.analysis.flowmap import FlowMap
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.analysis.sensors import Sensor, nominal_inputs, output_model
from tethercontrol.controllers.estimation import biased_sensors, coordinate_scales
from tethercontrol.controllers.output_feedback import held_process_noise, wrapped_sensors
from tethercontrol.controllers.periodic_kalman import augmented
from tethercontrol.errors import InputError
from tethercontrol.sim.contract import MeasuredController, SampledController
from tethercontrol.sim.reading_pattern import ReadingPattern

DEFAULT_TOLERANCE = 1e-8  # the flow's, in its scaled variables (tc.simulate's rtol and atol); P's is a tenth
BIAS_PRIOR = 10.0  # an estimated bias's prior standard deviation, in its sensor's reading deviations


@dataclass
class EKFDesign:
    """The extended Kalman filter of :func:`with_ekf` (``controller.design``).

    Attributes
    ----------
    lin : LinearModel
        The operating point's model on the wrapped controller's inputs with the sensors as outputs.
    sensors : tuple of Sensor
        The sensors, in the order of the readings.
    Q_d, R_d : numpy.ndarray
        Process-noise covariance over one sample [SI^2] and each reading's variance [unit^2].
    initial_state : numpy.ndarray
        The first prediction x^-_0 = [q; q'] (absolute, model order, SI).
    initial_covariance : numpy.ndarray
        Its covariance P-_0 [SI^2].
    sample_time : float
        [s].
    tolerance : float
        The flow's integration tolerance (scaled variables; sensitivities a tenth of it).
    pattern : ReadingPattern
        Which samples get a fresh reading of each sensor and how old it is (``sim.reading_pattern``).
    biased : tuple of int
        The sensors (indices) whose biases the filter estimates (module docstring).
    """

    lin: LinearModel
    sensors: tuple[Sensor, ...]
    Q_d: np.ndarray
    R_d: np.ndarray
    initial_state: np.ndarray
    initial_covariance: np.ndarray
    sample_time: float
    tolerance: float
    pattern: ReadingPattern
    biased: tuple[int, ...] = ()


def default_covariance(lin: LinearModel) -> np.ndarray:
    """P-_0 by default (module docstring): diag(s_k^2, (s_k Omega_c)^2) [SI^2], s_k 0.01 rad for the
    angles theta and phi, 1 m for every other coordinate."""
    scales = coordinate_scales(lin)
    return np.diag(np.concatenate([scales, scales * lin.orbital_rate]) ** 2)


def _initial_state(lin: LinearModel, initial: Mapping[str, float] | None) -> np.ndarray:
    state = np.array(lin.state, float)
    if initial is None:
        return state
    if not isinstance(initial, Mapping):
        raise InputError("initial", f"must be a mapping of state names to offsets from the operating point (got {initial!r:.80})")
    for name, value in initial.items():
        if name not in lin.state_names:
            raise InputError(f"initial[{name!r}]", f"unknown state; known: {', '.join(lin.state_names)}")
        state[lin.state_names.index(name)] += checks.finite_number(value, f"initial[{name!r}]")
    return state


def _initial_covariance(lin: LinearModel, covariance: np.ndarray | None) -> np.ndarray:
    if covariance is None:
        return default_covariance(lin)
    size = 2 * lin.model.n_q
    try:
        p = np.array(covariance, float)
    except (TypeError, ValueError):
        p = None
    if p is None or p.shape != (size, size) or not np.all(np.isfinite(p)):
        raise InputError("covariance", f"must be a finite {size} x {size} matrix (states of lin, SI^2)")
    scale = np.abs(p).max()
    if np.abs(p - p.T).max() > 1e-12 * scale or np.linalg.eigvalsh(0.5 * (p + p.T)).min() < -1e-12 * scale:
        raise InputError("covariance", "must be symmetric positive semidefinite")
    return 0.5 * (p + p.T)


def with_ekf(
    controller: SampledController,
    lin: LinearModel,
    sensors: Sequence[Sensor],
    *,
    noise: Mapping[str, float] | None = None,
    initial: Mapping[str, float] | None = None,
    covariance: np.ndarray | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
) -> ExtendedKalmanController:
    """Wrap a sampled controller in an extended Kalman filter on the nonlinear model (module docstring).

    Parameters
    ----------
    controller
        A ``SampledController`` designed on ``lin``'s model (its ``inputs`` among ``lin``'s).
    lin
        The linear model (``tc.linearize``): its model, operating point (the first prediction), nominal
        inputs (held on the inputs the controller does not set) and damping coefficient.
    sensors
        ``tc.Sensor`` objects with noise > 0, each with a period (unset: the controller's sample time)
        that is a ratio p / q of the controller's sample time, and any latency >= 0.
    noise
        Process-noise intensity by coordinate name [unit^2/s^3] (``estimation.default_process_noise``).
    initial
        The first prediction's offsets from the operating point by state name [rad, m, rad/s, m/s].
    covariance
        P-_0, states x states [SI^2] (symmetric positive semidefinite); default :func:`default_covariance`.
    tolerance
        The flow's integration tolerance in its scaled variables (> 0).

    Returns
    -------
    ExtendedKalmanController
        A ``MeasuredController`` for ``tc.simulate``; ``.design`` is the :class:`EKFDesign`,
        ``.controller`` the wrapped controller.
    """
    sample_time, sensors, measured, pattern = wrapped_sensors(controller, lin, sensors)
    q_d = held_process_noise(measured, noise, sample_time)
    r_d = np.diag([s.variance(sample_time) for s in sensors])
    design = EKFDesign(
        measured,
        sensors,
        q_d,
        r_d,
        _initial_state(lin, initial),
        _initial_covariance(lin, covariance),
        sample_time,
        checks.positive_number(tolerance, "tolerance"),
        pattern,
        biased_sensors(sensors),
    )
    return ExtendedKalmanController(controller, design)


class ExtendedKalmanController(MeasuredController):
    """The wrapped controller fed with the extended Kalman filter's estimate (module docstring).

    ``estimate`` is the corrected x^ of the last sample, ``covariance`` its P [SI^2], ``gain`` its K
    (states x sensors, zero columns for the sensors not fresh there); ``predicted`` and
    ``predicted_covariance`` are the next sample's x^- and P-. With latencies or biases
    ``covariance``, ``gain``, ``predicted`` and ``predicted_covariance`` are the augmented state's
    (module docstring), ``estimate`` the current state's and ``bias`` the estimated biases."""

    def __init__(self, controller: SampledController, design: EKFDesign):
        self.controller, self.design = controller, design
        self.input_names = tuple(controller.input_names)
        self.sample_time = design.sample_time
        self.sensors = design.sensors
        self.state_names = design.lin.state_names
        lin = design.lin
        self._nominal = nominal_inputs(lin)
        self._rows = [lin.model.input_names.index(name) for name in self.input_names]
        self._h = output_model(lin.model, design.sensors)
        self._flow = FlowMap(lin.model, self._nominal, lin.damping_coefficient, design.tolerance)
        self._restart()

    def _restart(self) -> None:
        design = self.design
        self._past = past = design.pattern.depth + 1  # blocks: x_k, ..., x_k-D, then the biases
        prior = [(BIAS_PRIOR * self.sensors[i].deviation(self.sample_time)) ** 2 for i in design.biased]
        self.predicted = np.concatenate([np.tile(design.initial_state, past), np.zeros(len(prior))])
        blocks = np.kron(np.ones((past, past)), design.initial_covariance)
        self.predicted_covariance = scipy.linalg.block_diag(blocks, np.diag(prior))
        self.estimate, self.covariance = design.initial_state.copy(), self.predicted_covariance.copy()
        self.bias = np.zeros(len(prior))
        self.gain = np.zeros((self.predicted.size, len(self.sensors)))
        # every model input held before each of the last D + 1 samples [N]: row j before sample k - j
        self._inputs = np.tile(self._nominal, (past, 1))

    def take_events(self) -> list[tuple[float, str]]:
        return self.controller.take_events()

    def update(self, t: float, y: np.ndarray) -> np.ndarray:
        if t == 0.0:
            self._restart()
        design, c = self.design, self.design.lin.damping_coefficient
        n = design.initial_state.size
        fresh, delays, offsets = design.pattern.phase(round(t / self.sample_time))
        h, big_h = np.zeros(len(self.sensors)), np.zeros((len(self.sensors), self.predicted.size))
        for d, delta in sorted(set(zip(delays[fresh], offsets[fresh], strict=True))):  # each read x_k-d, as it was then
            rows = fresh & (delays == d) & (offsets == delta)
            block = slice(d * n, (d + 1) * n)
            read, through, phi = self._read_between(t, d, delta, self.predicted[block])
            value, jacobian, _ = self._h(read, through, max(0.0, t - d * self.sample_time + delta), c)
            h[rows] = np.array(value).ravel()[rows]
            big_h[rows, block] = np.array(jacobian)[rows] @ phi
        for k, i in enumerate(design.biased):  # y = h + b
            h[i] += self.predicted[self._past * n + k]
            big_h[i, self._past * n + k] = 1.0
        p, gain = self.predicted_covariance, np.zeros_like(self.gain)
        corrected, self.covariance = self.predicted.copy(), p.copy()
        if fresh.any():
            h_f, r_f = big_h[fresh], design.R_d[np.ix_(fresh, fresh)]
            gain[:, fresh] = np.linalg.solve(h_f @ p @ h_f.T + r_f, h_f @ p).T  # P H^T S^-1 (S symmetric)
            corrected = self.predicted + gain[:, fresh] @ (np.asarray(y, float)[fresh] - h[fresh])
            keep = np.eye(p.shape[0]) - gain[:, fresh] @ h_f
            self.covariance = keep @ p @ keep.T + gain[:, fresh] @ r_f @ gain[:, fresh].T
        self.gain, self.estimate, self.bias = gain, corrected[:n], corrected[self._past * n :]
        u = np.asarray(self.controller.compute(t, self.estimate), float).ravel()
        held = self._nominal.copy()
        held[self._rows] = u
        self._inputs = np.vstack([held, self._inputs[:-1]])
        self._predict(t, corrected)
        return u

    def _read_between(self, t: float, d: int, delta: float, past: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(the state a reading delta [s] after sample k - d saw, the inputs then, its derivative with
        respect to x_k-d): the flow from ``past`` = x_k-d over delta under the input held from that
        sample (module docstring); ``past``, the inputs held before the sample and I where delta = 0
        or the reading was taken at t = 0 (before the run the plant was at rest)."""
        start = t - d * self.sample_time
        if delta == 0.0 or start + delta <= 0.0:
            return past, self._inputs[d], np.eye(past.size)
        flow, held = self._flow, self._inputs[d - 1]
        end, sens, _ = flow.sensitivities(flow.to_scaled(past), start=flow.rate * start, span=flow.rate * delta, held=held)
        return flow.to_si(end), held, flow.sensitivity_to_si(sens)

    @property
    def _held(self) -> np.ndarray:
        """Every model input held since the last sample [N]."""
        return self._inputs[0]

    def _predict(self, t: float, corrected: np.ndarray) -> None:
        """x^- and P- at t + T from x^ and P at t under the held inputs (module docstring, step 3),
        the past states shifted down a block."""
        flow, rate, n, design = self._flow, self._flow.rate, self.estimate.size, self.design
        blocks, biases = corrected[: self._past * n], corrected[self._past * n :]
        end, sens, _ = flow.sensitivities(
            flow.to_scaled(blocks[:n]), start=rate * t, span=rate * self.sample_time, held=self._held
        )
        phi = scipy.linalg.block_diag(augmented(flow.sensitivity_to_si(sens), self._past - 1), np.eye(biases.size))
        self.predicted = np.concatenate([flow.to_si(end), blocks[:-n], biases])
        covariance = phi @ self.covariance @ phi.T
        covariance[:n, :n] += design.Q_d
        walks = [self.sensors[i].bias_walk ** 2 * self.sample_time for i in design.biased]
        covariance[self._past * n :, self._past * n :] += np.diag(walks)
        self.predicted_covariance = 0.5 * (covariance + covariance.T)

    def state_estimate(self) -> np.ndarray:
        return self.estimate
