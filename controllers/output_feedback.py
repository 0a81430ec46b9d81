"""Output feedback for any sampled controller: a steady-state discrete Kalman filter in front of it.

Built from a sampled controller designed on ``lin``'s model (``lqr(..., sample_time=T)``, ``mpc``)::

    controller = tc.controllers.with_estimator(mpc_controller, lin, sensors, noise={...})

The result is a ``MeasuredController``: every T seconds (the wrapped controller's sample time) the
simulator hands it the readings; it corrects its prediction with them (filter gain
K_f = P C^T (C P C^T + R)^-1, P the a-priori covariance of the discrete Riccati equation on the
zero-order-hold Eq. (31) model), lets the wrapped controller compute its inputs from the estimate,
and predicts the next sample's state with them.

Sensor rates and latencies (``estimation.sampled_sensors``, ``sim.reading_pattern``): a sensor of
period m T gives a fresh reading at the samples k = 0, m, 2m, ... only (the simulator repeats it in
between), so the filter corrects at sample k with the sensors whose m divides k; a period p T / q
gives one where (k q) mod p < q, r T / q older than its latency (r that remainder). The gain is then
periodic over the hyper-period M = lcm(p_i) samples: K_f[k mod M] from the periodic a-priori
covariance P[j], whose phase-0 value solves the discrete Riccati equation of the system lifted over
one hyper-period (correlated process and measurement noise, scipy's ``s=``) and whose other phases
follow by the recursion (:func:`periodic_filter`). An age of d samples is modelled by augmenting the
state with the d past states, z_k = [x_k; x_k-1; ...; x_k-D] (D the largest delay), so the reading
h(x_k-d) is a row of the augmented C: the filter is then exactly the Kalman filter of the delayed
measurement (a fixed-lag smoother of the past states), at no more cost than a larger state. An age
a that is not a whole number of samples, d T - delta with d = ceil(a / T), reads x(t_k-d + delta) =
Phi(delta) x_k-d + Gamma(delta) u_k-d under the input held from sample k - d: the row C Phi(delta)
in block d and a feedthrough C Gamma(delta) + D of that input (:func:`read_between`); the process
noise over those delta seconds is left out of the reading (it is in the next state's); with a period of
p T / q the rows (and the feedthrough) change with the phase. Without rates or latencies (every
period T, unset or a whole fraction T / q, no latency) M = 1, D = 0 and the filter is the
steady-state one, computed as before.
Noise: R = diag(sigma_i^2), each reading's variance; the process noise is the LQG's acceleration
disturbance on every coordinate (``estimation.default_process_noise``, overridden by ``noise``),
integrated over the hold (Van Loan). Refused (InputError): a controller that is not sampled, a
sensor without noise or whose period is not a ratio p / q of the sample time, and sensors
that do not see a mode that is not asymptotically stable (naming ``sensors`` and the modes).

Biases: a sensor with a ``bias_walk`` s_b [unit/sqrt(s)] has its bias b estimated as a state of the
filter, a random walk b_k+1 = b_k + w_b (variance s_b^2 T per sample), read as y = h(x) + b: the
model's state becomes [x; b] (then its past copies for latencies) and the filter is the periodic one
of that model. A bias the readings cannot tell from the plant's state (the pair is not detectable at
the walk's eigenvalue 1, e.g. a constant offset of a reading the plant holds still) is refused,
naming the sensors. The readings' variance is ``Sensor.variance`` (the white noise of its density or
deviation, plus a quantization step's q^2 / 12).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from tethercontrol import checks
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.analysis.sensors import Sensor, nominal_inputs, output_model, with_sensors
from tethercontrol.controllers.estimation import (
    biased_sensors,
    blind_modes,
    process_noise,
    sampled_sensors,
    with_bias_states,
    zero_order_hold,
)
from tethercontrol.controllers.periodic_kalman import PeriodicFilter, periodic_filter
from tethercontrol.errors import InputError
from tethercontrol.sim.contract import MeasuredController, SampledController
from tethercontrol.sim.reading_pattern import ReadingPattern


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
        The a-priori (predicted) error covariance of the steady-state filter at the samples k = 0 mod M
        [SI^2]; of the augmented state z = [x_k; ...; x_k-D] where a sensor has a latency.
    K_f : numpy.ndarray
        The filter (correction) gain at those samples, (augmented) states x sensors.
    sample_time : float
        [s].
    y0 : numpy.ndarray
        The readings at the operating point (noise- and bias-free) [SI].
    pattern : ReadingPattern
        Which samples get a fresh reading of each sensor and how old it is (``sim.reading_pattern``:
        its ``periods`` [samples], the latencies' ``delays`` [samples] and ``offsets`` [s], ``depth``).
    filter : PeriodicFilter or None
        The (augmented, periodic) filter: its matrices, P[j] and K_f[j] for every phase j of the
        hyper-period (None: the one-phase filter of P and K_f, every sensor every sample, none late,
        no bias estimated; the controller fills it in).
    biased : tuple of int
        The sensors (indices into ``sensors``) whose biases the filter estimates (module docstring).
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
    pattern: ReadingPattern
    filter: PeriodicFilter | None = field(default=None, repr=False)
    biased: tuple[int, ...] = ()

    def error_matrix(self) -> np.ndarray:
        """The estimation error from one prediction to the next, e-_k+1 = A_d (I - K_f C) e-_k (stable:
        spectral radius < 1); with rates or latencies, over one hyper-period from a sample k = 0 mod M
        (the product of the phases' A (I - K_f[j] C), augmented)."""
        if self.filter is None:
            return self.A_d @ (np.eye(self.A_d.shape[0]) - self.K_f @ self.lin.C)
        return self.filter.error_matrix()

    def filter_state_names(self) -> list[str]:
        """The rows of P and K_f: the state names, then each estimated bias's ``"bias_<sensor>"``,
        then, with latencies, each past block's as ``"<state>[k-d]"``."""
        names = list(self.lin.state_names) + [f"bias_{self.sensors[i].name}" for i in self.biased]
        return names + [f"{name}[k-{d}]" for d in range(1, self.pattern.depth + 1) for name in names]

    def to_dict(self) -> dict:
        """JSON-ready: ``system``, ``state_names`` (the filter's, :meth:`filter_state_names`),
        ``input_names``, ``sensor_names``, ``sample_time`` [s], ``gain`` (K_f rows by state, the
        phase-0 gain), the sensors' ``periods`` and latencies' ``delays`` [samples] and the filter's
        spectral radius (per hyper-period)."""
        return {
            "system": self.lin.model.system.name,
            "state_names": self.filter_state_names(),
            "input_names": list(self.lin.input_names),
            "sensor_names": [s.name for s in self.sensors],
            "sample_time": self.sample_time,
            "gain": self.K_f.tolist(),
            "periods": list(self.pattern.periods),
            "delays": list(self.pattern.delays),
            "spectral_radius": float(np.abs(np.linalg.eigvals(self.error_matrix())).max()),
        }

    def to_dataframe(self):
        """The filter gain K_f (phase 0): one row per state of the filter (index ``state``,
        :meth:`filter_state_names`), one column per sensor."""
        import pandas as pd

        frame = pd.DataFrame(self.K_f, index=self.filter_state_names(), columns=[s.name for s in self.sensors])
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
) -> tuple[float, tuple[Sensor, ...], LinearModel, ReadingPattern]:
    """The checks of a filter in front of ``controller`` (module docstring; InputError naming the
    argument): (its sample time [s], the sensors, ``lin`` on the controller's inputs with the
    sensors as outputs, and their reading pattern: ``estimation.sampled_sensors``)."""
    checks.instance(lin, "lin", LinearModel, "a LinearModel (tc.linearize)")
    checks.instance(controller, "controller", SampledController, "a SampledController (e.g. lqr(..., sample_time=T) or mpc(...))")
    if isinstance(controller, MeasuredController):
        raise InputError("controller", "already measures its sensors: wrap a controller that computes from the state")
    if controller.actuators is not None:
        raise InputError(
            "controller", "reads its actuators' states, which this filter does not estimate: design it without actuators="
        )
    sample_time = checks.positive_number(controller.sample_time, "controller.sample_time")
    sensors, pattern = sampled_sensors(sensors, sample_time)
    inputs = checks.names(controller.input_names, "controller.input_names", lin.input_names, what="input")
    measured = with_sensors(lin.select_inputs(list(inputs)), sensors)
    blind = blind_modes(measured)
    if blind:
        raise InputError("sensors", f"{[s.name for s in sensors]} do not see modes that are not asymptotically stable: {blind}")
    return sample_time, sensors, measured, pattern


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
        ``tc.Sensor`` objects with noise > 0, each with a period (unset: the controller's sample time)
        that is a ratio p / q of the controller's sample time, and any latency >= 0.
    noise
        Process-noise intensity by coordinate name [unit^2/s^3] (``estimation.default_process_noise``).

    Returns
    -------
    EstimatedController
        A ``MeasuredController`` for ``tc.simulate``; ``.design`` is the :class:`EstimatorDesign`,
        ``.controller`` the wrapped controller.
    """
    sample_time, sensors, measured, pattern = wrapped_sensors(controller, lin, sensors)
    a_d, b_d = zero_order_hold(measured.A, measured.B, sample_time)
    q_d = held_process_noise(measured, noise, sample_time)
    r_d = np.diag([s.variance(sample_time) for s in sensors])
    biased = biased_sensors(sensors)
    if pattern.hyper_period == 1 and pattern.depth == 0 and not biased:  # the steady-state filter, exactly as before
        p = scipy.linalg.solve_discrete_are(a_d.T, measured.C.T, q_d, r_d)
        gain = p @ measured.C.T @ np.linalg.inv(measured.C @ p @ measured.C.T + r_d)
        periodic = None  # EstimatedController makes the one-phase filter of it
    else:
        phases = [pattern.phase(j) for j in range(pattern.hyper_period)]
        fresh, delays = np.array([f for f, _, _ in phases]), np.array([d for _, d, _ in phases])
        models = [
            with_biases(a_d, b_d, q_d, read_between(measured, offsets)[0], sensors, biased, sample_time)
            for _, _, offsets in phases
        ]
        a_f, b_f, q_f, _ = models[0]
        periodic = periodic_filter(a_f, b_f, q_f, np.array([c_f for *_, c_f in models]), r_d, fresh, delays)
        p, gain = periodic.P[0], periodic.K[0]
    y0 = np.array(output_model(lin.model, sensors)(lin.state, nominal_inputs(lin), lin.t0, lin.damping_coefficient)[0]).ravel()
    design = EstimatorDesign(measured, sensors, a_d, b_d, q_d, r_d, p, gain, sample_time, y0, pattern, periodic, biased)
    return EstimatedController(controller, design)


def read_between(measured: LinearModel, offsets: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """(C', D') of readings taken ``offsets[i]`` = delta [s] after a sample (module docstring): from
    x(t_k + delta) = Phi(delta) x_k + Gamma(delta) u_k under the held u_k, C'_i = C_i Phi(delta) and
    D'_i = C_i Gamma(delta) + D_i (C and D where delta = 0)."""
    c, d = measured.C.copy(), measured.D.copy()
    for i, delta in enumerate(offsets):
        if delta > 0.0:
            phi, gamma = zero_order_hold(measured.A, measured.B, delta)
            c[i], d[i] = measured.C[i] @ phi, measured.C[i] @ gamma + measured.D[i]
    return c, d


def with_biases(
    a_d: np.ndarray, b_d: np.ndarray, q_d: np.ndarray, c: np.ndarray, sensors: Sequence[Sensor], biased: Sequence[int], dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The zero-order-hold model and readings (``a_d``, ``b_d``, ``q_d``, ``c``) with the ``biased``
    sensors' biases as random-walk states (module docstring): [x; b], Q = blkdiag(Q_d, s_b^2 dt);
    ``estimation.with_bias_states`` refuses a bias the readings cannot tell from the state."""
    a_f, c_f = with_bias_states(a_d, c, sensors, biased, discrete=True)
    q_f = scipy.linalg.block_diag(q_d, np.diag([sensors[i].bias_walk ** 2 * dt for i in biased]))
    return a_f, np.vstack([b_d, np.zeros((len(biased), b_d.shape[1]))]), q_f, c_f


class EstimatedController(MeasuredController):
    """The wrapped controller fed with the filter's estimate (module docstring); ``estimate`` is the
    current x^ - x0 [SI], ``bias`` the estimated biases of the sensors ``design.biased`` [unit]."""

    def __init__(self, controller: SampledController, design: EstimatorDesign):
        if design.filter is None:  # every sensor every sample, none late: the one-phase filter of P, K_f
            count = len(design.sensors)
            design = dataclasses.replace(
                design,
                filter=PeriodicFilter(
                    design.A_d,
                    design.B_d,
                    design.Q_d,
                    design.lin.C[None],
                    design.R_d,
                    np.ones((1, count), bool),
                    design.P[None],
                    design.K_f[None],
                ),
            )
        self.controller, self.design = controller, design
        self.input_names = tuple(controller.input_names)
        self.sample_time = design.sample_time
        self.sensors = design.sensors
        self.state_names = design.lin.state_names
        # per phase, each reading's feedthrough and the row of the inputs held when it was taken
        phases = [design.pattern.phase(j) for j in range(design.filter.hyper_period)]
        self._feedthrough = np.array([read_between(design.lin, offsets)[1] for _, _, offsets in phases])
        self._input_rows = np.array([np.where(offsets > 0.0, delays - 1, delays) for _, delays, offsets in phases])
        self._restart()

    def _restart(self) -> None:
        size = self.design.filter.A.shape[0]
        self._predicted = np.zeros(size)  # z^-, augmented with the past states where sensors are late
        self.estimate = np.zeros(self.design.A_d.shape[0])
        self.bias = np.zeros(len(self.design.biased))  # of the sensors design.biased [unit]
        # du held before each of the last D + 1 samples: row j before sample k - j (zero before the run)
        self._inputs = np.zeros((self.design.pattern.depth + 1, len(self.input_names)))

    def take_events(self) -> list[tuple[float, str]]:
        return self.controller.take_events()

    def update(self, t: float, y: np.ndarray) -> np.ndarray:
        if t == 0.0:
            self._restart()
        design, lin, periodic = self.design, self.design.lin, self.design.filter
        phase = round(t / self.sample_time) % periodic.hyper_period
        # each reading under the inputs held when it was taken: before sample k - d (row d), or, taken
        # delta after it, from it on (row d - 1)
        through = np.einsum("ij,ij->i", self._feedthrough[phase], self._inputs[self._input_rows[phase]])
        innovation = np.asarray(y, float) - design.y0 - through - periodic.C[phase] @ self._predicted
        corrected = self._predicted + periodic.K[phase] @ innovation
        n = design.A_d.shape[0]
        self.estimate, self.bias = corrected[:n], corrected[n : n + len(design.biased)]
        u = np.asarray(self.controller.compute(t, lin.state + self.estimate), float).ravel()
        held = u - lin.inputs
        self._inputs = np.vstack([held, self._inputs[:-1]])
        self._predicted = periodic.A @ corrected + periodic.B @ held
        return u

    def state_estimate(self) -> np.ndarray:
        return self.design.lin.state + self.estimate
