"""LQG: the LQR gain on a steady-state Kalman filter's estimate, closing the loop through sensors.

Built like every family (``tethercontrol.controllers``)::

    controller = tc.controllers.lqg(lin, inputs, sensors, weights={...}, noise={...}, limits=Limits(...))

``sensors`` are :class:`~tethercontrol.system.sensor_declarations.Sensor` objects (``tc.Sensor("los_phi_1", noise=1e-4,
sample_period=5.0)``), every one with noise > 0 and the same sample period T, the controller's sample time. The
design is continuous-time on the Eq. (31) model with the sensors as outputs (``tc.with_sensors``): K is
:func:`~tethercontrol.controllers.linear_quadratic.lqr`'s design on ``inputs`` with ``weights``, L the Kalman filter
gain (python-control ``lqe``) for R = diag(sigma_i^2 T) and process noise W = diag(w_k) [unit^2/s^3] on every
coordinate's acceleration (:func:`default_process_noise`, overridden by ``noise`` by coordinate name). The controller
(:class:`LQGController`, a ``MeasuredController``) is handed the readings y = h(x, u) + bias + sigma N(0, 1) every
T seconds by the simulator (``tc.simulate(..., seed=)``), propagates the estimate over the hold and returns
u = clip(u0 - K x^, low, high). Refused (InputError): a mode no sensor sees (``tc.observability``) that is not
asymptotically stable (naming ``sensors`` and the modes), a sensor latency > 0 (the filter does not model it), and a
sample period whose sampled linear closed loop (:meth:`LQGDesign.sampled_closed_loop_matrix`) has a spectral radius
>= 1 (naming ``sensors[0].sample_period``). A sensor with a ``bias_walk`` s_b has its bias estimated as a state of
the filter, b' = w_b of intensity s_b^2 [unit^2/s] (:func:`with_bias_states`; refused where the readings cannot
tell it from the state). ``actuators=``: the design on the model with their states (``lqr``'s), the filter's
model too (:meth:`LQGDesign.plant_model`).
The filter, the noise model, the measurement and the measured checks: docs/sensors.md, "LQG (tests/test_lqg.py)".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg

from tethercontrol import checks
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.analysis.observation import observability
from tethercontrol.analysis.sensors import Sensor, nominal_inputs, output_model, with_sensors
from tethercontrol.controllers.limits import Limits
from tethercontrol.controllers.linear_quadratic import DEFAULT_SCALES, LQRDesign, lqr, sample_time_within_orbit
from tethercontrol.errors import InputError
from tethercontrol.sim.contract import MeasuredController
from tethercontrol.sim.reading_pattern import ReadingPattern
from tethercontrol.system.actuator_declarations import Actuator


def default_process_noise(lin: LinearModel) -> dict[str, float]:
    """The default process-noise intensities by coordinate name (module docstring).

    Parameters
    ----------
    lin
        The linear model (its coordinates and orbital rate).

    Returns
    -------
    dict of str to float
        Coordinate name -> w = scale^2 Omega_c^3 [rad^2/s^3 or m^2/s^3], scale 0.01 rad for theta and
        phi, 1 m for every other coordinate.
    """
    scales = coordinate_scales(lin)
    return {name: float(scale**2 * lin.orbital_rate**3) for name, scale in zip(lin.model.coordinate_names, scales, strict=True)}


def coordinate_scales(lin: LinearModel) -> np.ndarray:
    """Each coordinate's scale, model order: 0.01 rad for theta and phi, 1 m for every other
    coordinate (``linear_quadratic.DEFAULT_SCALES``)."""
    return np.array(
        [DEFAULT_SCALES["angle" if name.split("_")[0] in ("theta", "phi") else "length"] for name in lin.model.coordinate_names]
    )


SAMPLED_FILTER = "with_estimator(lqr(lin, inputs, sample_time=T), lin, sensors) models rates and latencies"


def filter_sensors(sensors: object, sample_time: float | None = None) -> tuple[Sensor, ...]:
    """The sensors of LQG's continuous filter, checked (errors name the entry and point to the sampled
    filter, ``SAMPLED_FILTER``): noise > 0, no latency, and a common sample period: the given
    ``sample_time`` [s] (a sensor may leave its period unset), or, without one, the first sensor's
    (every sensor must set it: it is the controller's sample time)."""
    sensors = _noisy_sensors(sensors)
    for k, sensor in enumerate(sensors):
        if sample_time is None and sensor.sample_period is None:
            raise InputError(f"sensors[{k}].sample_period", "must be set: it is the LQG controller's sample time")
        period = sensors[0].sample_period if sample_time is None else sample_time
        if sensor.sample_period is not None and sensor.sample_period != period:
            which = "the first sensor's" if sample_time is None else "the controller's sample time"
            raise InputError(f"sensors[{k}].sample_period", f"must equal {which} {period:g} s in lqg's filter; {SAMPLED_FILTER}")
        if sensor.latency != 0.0:
            raise InputError(f"sensors[{k}].latency", f"lqg's continuous filter takes no latency (use 0); {SAMPLED_FILTER}")
    return sensors


def sampled_sensors(sensors: object, sample_time: float) -> tuple[tuple[Sensor, ...], ReadingPattern]:
    """The sensors of a sampled filter (``with_estimator``, ``with_ekf``), checked (errors name the
    entry): noise > 0, a ``sample_period`` that is unset or a ratio p / q of the controller's
    ``sample_time`` T [s], any latency L >= 0.

    Returns
    -------
    (sensors, pattern)
        The sensors, and which samples get a fresh reading of each and how old it is
        (``sim.reading_pattern.ReadingPattern``, the simulator's rule).
    """
    sensors = _noisy_sensors(sensors)
    return sensors, ReadingPattern.of(sensors, sample_time)


def _noisy_sensors(sensors: object) -> tuple[Sensor, ...]:
    """A non-empty list of tc.Sensor, each with noise > 0 (R positive definite)."""
    if isinstance(sensors, (str, Sensor)) or not isinstance(sensors, Sequence) or not sensors:
        raise InputError("sensors", f"must be a non-empty list of tc.Sensor objects (got {sensors!r:.80})")
    for k, sensor in enumerate(sensors):
        checks.instance(sensor, f"sensors[{k}]", Sensor, "a tc.Sensor with noise and sample_period")
        if sensor.noise <= 0.0 and not sensor.noise_density and not sensor.quantization:
            raise InputError(f"sensors[{k}].noise", "must be > 0 for a Kalman filter (R must be positive definite)")
    return tuple(sensors)


def process_noise(lin: LinearModel, noise: Mapping[str, float] | None) -> np.ndarray:
    """W (coordinates x coordinates, diagonal) from the defaults overridden by ``noise``."""
    values = default_process_noise(lin)
    if noise is not None and not isinstance(noise, Mapping):
        raise InputError("noise", f"must be a mapping of coordinate names to intensities (got {noise!r:.80})")
    for name, value in (noise or {}).items():
        if name not in values:
            raise InputError(f"noise[{name!r}]", f"unknown coordinate; known: {', '.join(values)}")
        values[name] = checks.non_negative_number(value, f"noise[{name!r}]")
    return np.diag([values[name] for name in lin.model.coordinate_names])


def blind_modes(measured: LinearModel) -> str:
    """The modes the outputs of ``measured`` do not see that are not asymptotically stable, described
    ("mode 3 (length, tether 1, lambda/Omega = ...); ..."), or "" when there is none: a filter for them
    is impossible (no stabilising Riccati solution)."""
    blind = [
        o.mode
        for o in observability(measured)
        if not o.observed and o.mode.eigenvalue.real > -1e-9 * max(1.0, abs(o.mode.eigenvalue))
    ]
    return "; ".join(f"mode {m.index} ({m.kind}, tether {m.tether}, lambda/Omega = {m.eigenvalue:.4g})" for m in blind)


@dataclass
class LQGDesign:
    """An LQG design (``controller.design``; module docstring).

    Attributes
    ----------
    lqr : LQRDesign
        The state-feedback design (K, the model on the inputs, bounds).
    lin : LinearModel
        The model on the inputs with the sensors as outputs (C, D, ``output_names``).
    sensors : tuple of Sensor
        The sensors, in the rows of C.
    L : numpy.ndarray
        The filter gain, states x sensors.
    P : numpy.ndarray
        The steady-state estimation error covariance [SI^2].
    W, R : numpy.ndarray
        The process-noise intensity (coordinates, G = [0; I]) and the measurement-noise intensity
        diag(sigma^2 T) [unit^2 s].
    sample_time : float
        The sensors' sample period [s].
    y0 : numpy.ndarray
        The sensors' readings at the operating point (noise- and bias-free) [SI].
    biased : tuple of int
        The sensors (indices) whose biases the filter estimates: L and P span [x; b] then.
    """

    lqr: LQRDesign
    lin: LinearModel
    sensors: tuple[Sensor, ...]
    L: np.ndarray
    P: np.ndarray
    W: np.ndarray
    R: np.ndarray
    sample_time: float
    y0: np.ndarray
    biased: tuple[int, ...] = ()

    @property
    def K(self) -> np.ndarray:
        """The LQR gain, inputs x states."""
        return self.lqr.K

    @property
    def G(self) -> np.ndarray:
        """Where the process noise enters: [0; I] (accelerations on every coordinate), none on the
        actuators' states, then each estimated bias's walk."""
        return noise_input(self.lin.model.n_q, len(self.biased), self.plant_model()[0].shape[0] - self.lin.A.shape[0])

    def plant_model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of the plant as the loop sees it: ``lin``'s, or, for a design on actuator
        states (``lqr.actuated``), the model with them, its commands in and its readings
        C = [C_x, D_l, 0] (a lagged input's reading is its force's; rates read nothing) and D the
        direct inputs' columns only."""
        lin, actuated = self.lin, self.lqr.actuated
        if actuated is None:
            return lin.A, lin.B, lin.C, lin.D
        rows = [lin.input_names.index(a.input) for a in actuated.actuators]
        extra = actuated.A.shape[0] - lin.A.shape[0] - len(rows)
        c = np.hstack([lin.C, lin.D[:, rows], np.zeros((lin.C.shape[0], extra))])
        d = lin.D.copy()
        d[:, rows] = 0.0
        return actuated.A, actuated.B, c, d

    def filter_model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A_f, B_f, C_f, K_f): the filter's model, :meth:`plant_model` with the estimated biases
        as states (:func:`with_bias_states`), and the gain on its state [K, 0]."""
        a, b, c, _ = self.plant_model()
        extra = len(self.biased)
        a_f, c_f = with_bias_states(a, c, self.sensors, self.biased, discrete=False)
        b_f = np.vstack([b, np.zeros((extra, b.shape[1]))])
        return a_f, b_f, c_f, np.hstack([self.K, np.zeros((self.K.shape[0], extra))])

    def closed_loop_matrix(self) -> np.ndarray:
        """The linear closed loop of plant and filter in (x, x^): [[A, -B K], [L C, A - B K - L C]]
        (with biases or actuator states, the filter's A_f, B_f, C_f, K_f of :meth:`filter_model` and
        the plant's of :meth:`plant_model`)."""
        a, b, c, _ = self.plant_model()
        a_f, b_f, c_f, k_f = self.filter_model()
        return np.block([[a, -b @ k_f], [self.L @ c, a_f - b_f @ k_f - self.L @ c_f]])

    def sampled_closed_loop_matrix(self) -> np.ndarray:
        """The linear closed loop as :class:`LQGController` runs it, from sample to sample, in (x, x^):
        x_k+1 = A_d x_k - B_d K x^_k (the plant under the zero-order hold), x^_k+1 = Gamma_y C x_k +
        (Phi - Gamma_u K) x^_k (the held filter; the D terms cancel, as the innovation removes them)."""
        a, b, c, _ = self.plant_model()
        a_f, b_f, c_f, k_f = self.filter_model()
        a_d, b_d = zero_order_hold(a, b, self.sample_time)
        phi, gamma = zero_order_hold(a_f - self.L @ c_f, np.hstack([b_f, self.L]), self.sample_time)
        gamma_u, gamma_y = gamma[:, : b.shape[1]], gamma[:, b.shape[1] :]
        return np.block([[a_d, -b_d @ k_f], [gamma_y @ c, phi - gamma_u @ k_f]])


def lqg(
    lin: LinearModel,
    inputs: Sequence[str],
    sensors: Sequence[Sensor],
    *,
    weights: Mapping[str, float] | None = None,
    noise: Mapping[str, float] | None = None,
    limits: Limits | None = None,
    actuators: Sequence[Actuator] | None = None,
) -> LQGController:
    """LQG on the Eq. (31) model: LQR on ``inputs``, a Kalman filter on ``sensors`` (module docstring).

    Parameters
    ----------
    lin
        The linear model (``tc.linearize``).
    inputs
        The model inputs the controller sets, by name.
    sensors
        :class:`~tethercontrol.system.sensor_declarations.Sensor` objects, noise > 0, one common sample period [s].
    weights
        Q and R of the LQR by state or input name (``lqr``'s defaults).
    noise
        Process-noise intensity by coordinate name [unit^2/s^3] (:func:`default_process_noise`).
    limits
        Input bounds [N] (``lqr``'s rules).
    actuators
        Design on the model with these actuators' states (``lqr(..., actuators=)``): the filter
        estimates their forces from the commands it gives and the readings, and the controller runs
        only with these actuators.

    Returns
    -------
    LQGController
        A sampled controller for ``tc.simulate``; ``controller.design`` is the :class:`LQGDesign`.

    Raises
    ------
    InputError
        Bad sensors (named ``sensors[k].field``), a mode the sensors cannot see that is not
        asymptotically stable (``sensors``), bad noise, or anything ``lqr`` refuses.
    """
    checks.instance(lin, "lin", LinearModel, "a LinearModel (tc.linearize)")
    sensors = filter_sensors(sensors)
    sample_time = sample_time_within_orbit(sensors[0].sample_period, lin, "sensors[0].sample_period")
    state_feedback = lqr(lin, inputs, weights=weights, limits=limits, actuators=actuators).design
    measured = with_sensors(state_feedback.lin, sensors)
    blind = blind_modes(measured)
    if blind:
        raise InputError("sensors", f"{[s.name for s in sensors]} do not see modes that are not asymptotically stable: {blind}")
    biased = biased_sensors(sensors)
    w = scipy.linalg.block_diag(process_noise(lin, noise), np.diag([sensors[i].bias_walk ** 2 for i in biased]))
    r = np.diag([s.variance(sample_time) * sample_time for s in sensors])
    y0 = np.array(
        output_model(lin.model, sensors)(lin.state, nominal_inputs(state_feedback.lin), lin.t0, lin.damping_coefficient)[0]
    ).ravel()
    unsolved = LQGDesign(state_feedback, measured, sensors, np.zeros(0), np.zeros(0), w, r, sample_time, y0, biased)
    a_f, _, c_f, _ = unsolved.filter_model()
    gain, covariance, _ = control.lqe(a_f, unsolved.G, c_f, w, r)
    design = dataclasses.replace(unsolved, L=np.asarray(gain), P=np.asarray(covariance))
    radius = np.abs(np.linalg.eigvals(design.sampled_closed_loop_matrix())).max()
    if radius >= 1.0:
        fastest = np.abs(np.linalg.eigvals(design.closed_loop_matrix())).max()
        raise InputError(
            "sensors[0].sample_period",
            f"{sample_time:g} s is too long for this continuous design: the sampled closed loop has spectral radius "
            f"{radius:.4g} >= 1 (its fastest pole is {fastest:.3g} 1/s); sample faster or weigh the inputs more",
        )
    return LQGController(design)


def biased_sensors(sensors: Sequence[Sensor]) -> tuple[int, ...]:
    """The sensors (indices) whose biases a filter estimates: those with a ``bias_walk``."""
    return tuple(i for i, s in enumerate(sensors) if s.bias_walk > 0.0)


def noise_input(n_q: int, biases: int, actuator_states: int = 0) -> np.ndarray:
    """G = blkdiag([0; I], 0, I): the process noise as accelerations on the ``n_q`` coordinates of
    x = [q; q'], none on the ``actuator_states`` (their forces follow the commands), then one walk
    per estimated bias."""
    plant = np.vstack([np.zeros((n_q, n_q)), np.eye(n_q), np.zeros((actuator_states, n_q))])
    return scipy.linalg.block_diag(plant, np.eye(biases))


def with_bias_states(
    a: np.ndarray, c: np.ndarray, sensors: Sequence[Sensor], biased: Sequence[int], *, discrete: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(A_f, C_f): the state matrix ``a`` (discrete: a transition) with a random-walk state for the
    bias of each sensor in ``biased`` (a 1 on the diagonal, discrete; 0, continuous), and the readings
    ``c`` with a 1 in each one's column, y = C x + b. InputError naming ``sensors`` where a bias cannot
    be told from the state: the pair is not detectable at the walk's eigenvalue (PBH), which happens
    where the plant holds a state at any value that the biased sensor reads."""
    n, extra = a.shape[0], len(biased)
    if not extra:
        return a, c
    walk = np.eye(extra) if discrete else np.zeros((extra, extra))
    a_f = scipy.linalg.block_diag(a, walk)
    c_f = np.hstack([c, np.eye(len(sensors))[:, list(biased)]])
    pencil = np.vstack([a_f - (np.eye(n + extra) if discrete else 0.0), c_f])
    _, singular, vh = np.linalg.svd(pencil)
    if singular[-1] <= 1e-10 * singular[0]:  # a direction the readings never see, at the walk's eigenvalue
        hidden = [sensors[i].name for k, i in enumerate(biased) if abs(vh[-1, n + k]) > 1e-6]
        raise InputError(
            "sensors",
            f"the biases of {hidden} cannot be told from the state (their offset is one the plant can hold still): "
            "add a sensor that sees it, or give those sensors bias_walk = 0",
        )
    return a_f, c_f


def zero_order_hold(f: np.ndarray, g: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order hold of x' = F x + G v over dt: (e^{F dt}, int_0^dt e^{F s} ds G)."""
    n, m = f.shape[0], g.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = f, g
    exponential = scipy.linalg.expm(block * dt)
    return exponential[:n, :n], exponential[:n, n:]


class LQGController(MeasuredController):
    """The LQG law every ``sample_time`` s from the sensors' readings: feed back the estimate, then
    propagate it over the hold with the readings (module docstring). ``estimate`` is the current
    x^ - x0 [SI], ``bias`` the estimated biases of the sensors ``design.biased`` [unit];
    ``state_estimate()`` the absolute estimate the last inputs were computed from."""

    def __init__(self, design: LQGDesign):
        self.design = design
        self.input_names = design.lqr.lin.input_names
        self.state_names = design.lqr.designed_on.state_names
        self.actuators = design.lqr.actuators
        self.sample_time = design.sample_time
        self.sensors = design.sensors
        plant, _, _, self._feedthrough = design.plant_model()
        self._size = plant.shape[0]  # x, and the actuators' states where the design has them
        a_f, b_f, c_f, _ = design.filter_model()
        self._phi, gamma = zero_order_hold(a_f - design.L @ c_f, np.hstack([b_f, design.L]), design.sample_time)
        self._gamma_u, self._gamma_y = gamma[:, : len(self.input_names)], gamma[:, len(self.input_names) :]
        self._restart()

    def _restart(self) -> None:
        n = self._size
        self._filter = np.zeros(n + len(self.design.biased))  # [x^ - x0; b^]
        self.estimate, self.bias = self._filter[:n], self._filter[n:]
        self._used = self.estimate  # the estimate the last inputs came from
        self._applied = np.zeros(len(self.input_names))  # du held since the last sample

    def update(self, t: float, y: np.ndarray) -> np.ndarray:
        if t == 0.0:
            self._restart()
        design, lin = self.design, self.design.lin
        dy = np.asarray(y, float) - design.y0
        u = np.clip(lin.inputs - design.K @ self.estimate, design.lqr.low, design.lqr.high)
        du_measured, self._applied = self._applied, u - lin.inputs
        innovation_input = dy - self._feedthrough @ du_measured
        self._used = self.estimate
        self._filter = self._phi @ self._filter + self._gamma_u @ self._applied + self._gamma_y @ innovation_input
        n = self.estimate.size
        self.estimate, self.bias = self._filter[:n], self._filter[n:]
        return u

    def state_estimate(self) -> np.ndarray:
        return self.design.lin.state + self._used[: self.design.lin.A.shape[0]]  # the plant's x
