"""LQR on the Eq. (31) model (python-control), run as a controller in the nonlinear loop.

Built like every family (``tethercontrol.controllers``)::

    controller = tc.controllers.lqr(lin, inputs, weights={...}, limits=Limits(...), sample_time=None)

``inputs`` picks the model inputs by name (``tension_j`` for tension-controlled tethers, ``thrust_i_x|y|z``). The
design works on the subspace those inputs reach (modal PBH test, ``tethercontrol.analysis.modal``): modes they cannot
move (e.g. out-of-plane librations under reel tension alone) are named in ``controller.design.unreachable`` and keep
their open-loop eigenvalues; an unstable one stops the design with :class:`NotStabilizableError` instead of failing
inside the Riccati solver. ``weights``: the diagonals of Q and R by state or input name, over the defaults of Bryson's
rule w = 1/scale^2 (:func:`default_weights`). ``limits.bounds`` clip each input (default: reel tensions >= 0); a
tension window or a length excursion is refused (a linear state feedback cannot hold them; ``tc.controllers.mpc``
does). The controller returns absolute inputs u = clip(u0 - K (x - x0), low, high) about the operating point (x0, u0)
of ``lin``, integrated inside the simulator's DAE with K, x0, u0 and the bounds as DAE parameters (every design on
the same inputs shares one compiled DAE); ``sample_time`` [s]: a discrete design (control.dlqr on the zero-order-hold
model), applied as a sampled controller. ``actuators=``: the design on the model with those actuators' states
(``analysis.actuator_states``; its K also reads their forces, which the simulator hands it). Why the default scales: docs/decisions.md, "LQR default weights: elastic
rates unweighted, reel speeds at 0.1 m/s".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import control
import numpy as np
import scipy.linalg

from tethercontrol import checks
from tethercontrol.analysis.actuation import ActuatorCheck, actuated_loop
from tethercontrol.analysis.actuator_states import ActuatedModel, with_actuator_states
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.analysis.modal import ModalResult, Mode, modal_analysis
from tethercontrol.controllers.limits import Limits, checked_limits, merged_weights, weights_and_bounds
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model
from tethercontrol.sim.contract import ContinuousController, SampledController
from tethercontrol.system.actuator_declarations import Actuator

DEFAULT_SCALES = {
    "angle": 0.01,  # rad
    "length": 1.0,  # m: lengths and modal amplitudes
    "reel_speed": 0.1,  # m/s
    "tension": 10.0,  # N: reel tension inputs
    "drive": 10.0,  # N: crawler drive forces
    "thrust": 1.0,  # N: thrust components
}


class NotStabilizableError(InputError):
    """An unstable mode cannot be reached by the chosen inputs (an InputError naming ``inputs``)."""

    def __init__(self, message: str):
        super().__init__("inputs", message)


def unreachable_unstable(inputs: Sequence[str], modes: Sequence[Mode]) -> None:
    """Raise NotStabilizableError naming every unstable mode the inputs cannot reach (``modes``:
    the unreachable ones), with its kind, tether and lambda / Omega_c."""
    unstable = [m for m in modes if m.eigenvalue.real > 1e-9 * max(1.0, abs(m.eigenvalue))]
    if unstable:
        names = "; ".join(f"mode {m.index} ({m.kind}, tether {m.tether}, lambda/Omega = {m.eigenvalue:.4g})" for m in unstable)
        raise NotStabilizableError(f"{list(inputs)} cannot reach unstable modes: {names}")


# A weight may differ from its default (1/scale^2) by at most this factor, up for any weight and down
# for an input's: on the reel of retrieval_two_body, 1e20 times the default on tension_1 gives a gain
# whose closed loop is unstable (max Re lambda = +1.8e-3 1/s) and 1e100 on theta_1 fails the Riccati
# solver, as 1e-100 on tension_1 does (1e-20: +8.5e-8 1/s); within 1e16 every design measured is sound.
MAX_WEIGHT_RATIO = 1e12


def sample_time_within_orbit(sample_time: object, lin: LinearModel, field: str = "sample_time") -> float:
    """``sample_time`` [s] as a float: finite, > 0 and shorter than the orbital period 2 pi / Omega_c
    (a zero-order hold over an orbit or more has no useful discrete model)."""
    value = checks.positive_number(sample_time, field)
    period = 2.0 * np.pi / lin.orbital_rate
    if value >= period:
        raise InputError(field, f"must be shorter than the orbital period {period:.6g} s (got {value:g} s)")
    return value


def default_weights(lin: LinearModel) -> dict[str, float]:
    """The default diagonal weights of Q and R by name (Bryson's rule, module docstring).

    Parameters
    ----------
    lin
        The linear model (its state and input names).

    Returns
    -------
    dict of str to float
        Every state name -> 1/scale^2 [1/SI^2] (angles 1/(0.01 rad)^2, lengths and modal amplitudes
        1/(1 m)^2, angle rates a 0.01 rad swing at the orbital rate, reel speeds 1/(0.1 m/s)^2, elastic
        rates 0; a crawler's distance and speed as a length and a reel speed) and every input name ->
        1/(10 N)^2 (reel tension, crawler drive) or 1/(1 N)^2 (thrust).
    """
    weights = {}
    for name in lin.state_names:
        kind = name.removesuffix("_dot").split("_")[0]
        scale = DEFAULT_SCALES["angle"] if kind in ("theta", "phi") else DEFAULT_SCALES["length"]
        if name.endswith("_dot"):
            if kind in ("xi", "eta", "nu"):
                weights[name] = 0.0
                continue
            scale = DEFAULT_SCALES["reel_speed"] if kind in ("length", "crawler") else scale * lin.orbital_rate
        weights[name] = 1.0 / scale**2
    for name in lin.input_names:
        weights[name] = 1.0 / DEFAULT_SCALES[name.split("_")[0]] ** 2
    return weights


def quadratic_weights(
    lin: LinearModel, weights: Mapping[str, float] | None, extra: Mapping[str, float] | None = None
) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """Q and R (diagonal) of ``lin`` from the defaults overridden by ``weights`` (by state or input
    name), and the family's ``extra`` weights (named defaults, e.g. MPC's slack penalty) as merged."""
    defaults = {**default_weights(lin), **(extra or {})}
    if weights is not None and not isinstance(weights, Mapping):
        raise InputError("weights", f"must be a mapping of state or input names to weights (got {weights!r})")
    merged = merged_weights(defaults, weights)
    _require_usable_weights(lin, defaults, merged, weights or {})
    q = np.diag([merged[name] for name in lin.state_names])
    r = np.diag([merged[name] for name in lin.input_names])
    return q, r, {name: merged[name] for name in extra or {}}


def planned_weights(
    sub: LinearModel,
    actuators: Sequence[Actuator] | None,
    weights: Mapping[str, float] | None,
    extra: Mapping[str, float] | None = None,
) -> tuple[LinearModel | ActuatedModel, np.ndarray, np.ndarray, dict[str, float]]:
    """The model a design plans on (``sub``, or with the ``actuators``' states:
    ``analysis.actuator_states``), its diagonal Q and R (:func:`quadratic_weights`; each actuator
    state weighed by its name, ``force_<input>`` or ``force_<input>_dot``, default 0) and the
    family's ``extra`` weights as merged."""
    actuated = None if actuators is None else with_actuator_states(sub, actuators)
    forces = actuated.state_names[len(sub.state_names) :] if actuated is not None else ()
    q, r, merged = quadratic_weights(sub, weights, {**(extra or {}), **dict.fromkeys(forces, 0.0)})
    family = {name: merged[name] for name in extra or {}}
    if actuated is None:
        return sub, q, r, family
    return actuated, scipy.linalg.block_diag(q, np.diag([merged[name] for name in forces])), r, family


def _require_usable_weights(lin: LinearModel, defaults: Mapping[str, float], merged: Mapping[str, float], given) -> None:
    """Refuse weights the Riccati solvers cannot use: an input weight of 0 (R singular: the input
    would be free), every state weight 0 (nothing to regulate), a weight above MAX_WEIGHT_RATIO
    times its default or an input weight below its default over it (:data:`MAX_WEIGHT_RATIO`)."""
    if all(merged[name] == 0.0 for name in lin.state_names):
        raise InputError("weights", "every state weight is 0: weigh at least one state (Q = 0 has no stabilising gain)")
    for name in given:
        reference = defaults[name] if defaults[name] > 0.0 else max(defaults[n] for n in lin.state_names)
        low = reference / MAX_WEIGHT_RATIO if name in lin.input_names else 0.0
        if name in lin.input_names and merged[name] == 0.0:
            raise InputError(f"weights[{name!r}]", "must be > 0: an input weight of 0 makes R singular (the input costs nothing)")
        if not low <= merged[name] <= MAX_WEIGHT_RATIO * reference:
            raise InputError(
                f"weights[{name!r}]",
                f"must lie within {MAX_WEIGHT_RATIO:g} times its default {reference:.3g} (got {merged[name]:.3g}): "
                "the Riccati solution overflows or loses every digit beyond",
            )


def _reachable_basis(lin: LinearModel, modes: ModalResult) -> np.ndarray:
    """Orthonormal basis of the span of the reachable modes' right eigenvectors (real form)."""
    columns = []
    for mode in modes:
        if mode.controllable:
            columns.append(mode.vector.real)
            if abs(mode.eigenvalue.imag) > 0:
                columns.append(mode.vector.imag)
    basis, singular, _ = scipy.linalg.svd(np.column_stack(columns), full_matrices=False)
    return basis[:, singular > 1e-10 * singular[0]]


@dataclass
class LQRDesign:
    """An LQR gain on the selected inputs (``controller.design``).

    Attributes
    ----------
    lin : LinearModel
        The model restricted to the inputs.
    K : numpy.ndarray
        The gain, inputs x states [N per state unit]: u = u0 - K (x - x0).
    Q, R : numpy.ndarray
        The diagonal state and input weights used (module docstring).
    modes : ModalResult
        The open-loop modes with their reachability by the inputs.
    unreachable : list of Mode
        The modes the inputs cannot reach; they keep their open-loop eigenvalues.
    sample_time : float or None
        Sample time [s] of a discrete (zero-order-hold) design; None: continuous.
    low, high : numpy.ndarray
        Input bounds [N] (-inf/inf where open).
    actuated : ActuatedModel or None
        The model with actuator states the design was made on (``lqr(..., actuators=)``): K and Q
        then span its states z = [x; forces; rates] and u_c = u0 - K (z - z0); None: on ``lin``.
    """

    lin: LinearModel
    K: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    modes: ModalResult
    unreachable: list[Mode]
    sample_time: float | None
    low: np.ndarray
    high: np.ndarray
    actuated: ActuatedModel | None = None

    @property
    def designed_on(self) -> LinearModel | ActuatedModel:
        """The model of K's columns: ``actuated`` where the design has actuator states, else ``lin``."""
        return self.lin if self.actuated is None else self.actuated

    @property
    def actuators(self) -> tuple[Actuator, ...] | None:
        """The actuators whose states K reads (None: a design on ``lin`` alone)."""
        return None if self.actuated is None else self.actuated.actuators

    @property
    def closed_loop_matrix(self) -> np.ndarray:
        """A - B K of the model the design was made on [1/s] (with actuator states where it has them)."""
        model = self.designed_on
        return model.A - model.B @ self.K

    @property
    def closed_loop(self) -> LinearModel:
        """The linear closed loop dx' = (A - B K) dx as a LinearModel (for modal_analysis); a design
        with actuator states has none (its loop has more states than the plant's modes): use
        :attr:`closed_loop_matrix`."""
        if self.actuated is not None:
            raise InputError(
                "closed_loop", "a design on actuator states closes a larger loop than the plant's modes: use closed_loop_matrix"
            )
        return dataclasses.replace(self.lin, A=self.closed_loop_matrix)

    def closed_loop_modes(self) -> ModalResult:
        """The modal analysis of :attr:`closed_loop` (eigenvalues of A - B K / Omega_c)."""
        return modal_analysis(self.closed_loop)

    def actuator_check(self, actuators: Sequence[Actuator]) -> ActuatorCheck:
        """This continuous design closed through the first-order lags of ``actuators`` (one per input
        it commands at most): the poles with and without them, and the actuators it outruns
        (``tethercontrol.analysis.actuation``)."""
        if self.sample_time is not None:
            raise InputError(
                "actuators", f"the lag check is for continuous designs (this one samples every {self.sample_time:g} s)"
            )
        if self.actuated is not None:
            raise InputError("actuators", "this design is on its actuators' states already: its loop is closed_loop_matrix")
        return actuated_loop(self.lin, self.K, actuators)

    def inputs_at(self, x: np.ndarray) -> np.ndarray:
        """The absolute inputs [N] the design applies at state x (with the actuator states where the
        design has them): clip(u0 - K (x - x0), low, high)."""
        return np.clip(self.lin.inputs - self.K @ (x - self.designed_on.state), self.low, self.high)

    def to_dict(self) -> dict:
        """JSON-ready: ``system`` (name), ``state_names``, ``input_names``, the gain ``K`` (rows:
        inputs, columns: states) [N per state unit], ``sample_time`` [s] (None: continuous),
        :func:`~tethercontrol.controllers.limits.weights_and_bounds` (``state_weights``,
        ``input_weights``, ``low``, ``high``), ``closed_loop_eigenvalues`` (``real``, ``imag`` of
        A - B K's eigenvalues [rad/s]) and ``unreachable`` (indices of the unreachable open-loop modes).
        A design on actuator states has their names among ``state_names``."""
        lin, names = self.lin, self.designed_on.state_names
        eigenvalues = np.linalg.eigvals(self.closed_loop_matrix)
        return {
            "system": lin.model.system.name,
            "state_names": list(names),
            "input_names": list(lin.input_names),
            "K": self.K.tolist(),
            "sample_time": self.sample_time,
            **weights_and_bounds(names, lin.input_names, self.Q, self.R, self.low, self.high),
            "closed_loop_eigenvalues": {"real": eigenvalues.real.tolist(), "imag": eigenvalues.imag.tolist()},
            "unreachable": [m.index for m in self.unreachable],
        }

    def to_dataframe(self):
        """The gain K as a table: one row per input, one column per state [N per state unit]."""
        import pandas as pd

        return pd.DataFrame(self.K, index=list(self.lin.input_names), columns=list(self.designed_on.state_names))

    def plot(self):
        """A matplotlib Figure: log10 |K| (which input acts on which state), inputs and states named."""
        from tethercontrol.analysis.plotting import log_magnitude_image

        title = f"{self.lin.model.system.name}: LQR gain K"
        return log_magnitude_image(self.K, self.lin.input_names, self.designed_on.state_names, title)[0]


def lqr(
    lin: LinearModel,
    inputs: Sequence[str],
    *,
    weights: Mapping[str, float] | None = None,
    limits: Limits | None = None,
    sample_time: float | None = None,
    actuators: Sequence[Actuator] | None = None,
) -> LQRController | SampledLQRController:
    """LQR on the Eq. (31) model for the named inputs (module docstring).

    Parameters
    ----------
    lin
        The linear model (``tc.linearize``); the operating point (x0, u0) is its equilibrium.
    inputs
        The model inputs the controller sets, by name (``tension_j``, ``thrust_i_x|y|z``).
    weights
        Diagonal Q and R entries by state or input name, overriding :func:`default_weights`.
    limits
        Only ``bounds`` (clipped) [N]; default: reel tensions >= 0. Any other limit is refused.
    sample_time
        Sample time [s]: a discrete design (control.dlqr on the zero-order-hold model), applied as a
        sampled controller; default: continuous, integrated inside the simulator's DAE.
    actuators
        Design on the model with these actuators' states (``tc.Actuator`` on some of ``inputs``: lags
        and acceleration limits; ``analysis.actuator_states``): K also reads each actuator's force
        (and rate), Q weighs them by the names ``force_<input>`` (``force_<input>_dot``; default 0),
        and the controller runs only with these actuators (``tc.simulate(..., actuators=)``), reading
        their states from the simulator's. Default: the design ignores them (``actuator_check``).

    Returns
    -------
    LQRController or SampledLQRController
        A controller for ``tc.simulate(..., controller=...)``; ``controller.design`` is the
        :class:`LQRDesign`.

    Raises
    ------
    NotStabilizableError
        An unstable mode is unreachable by the inputs (an InputError naming ``inputs``).
    InputError
        No inputs or one named twice, a limit the LQR cannot hold, a bad weight (an input weight of
        0, every state weight 0, or one beyond MAX_WEIGHT_RATIO times its default), a sample time
        that is not finite, > 0 and shorter than the orbital period, or an actuator on an input not in
        ``inputs``, two on one, or one with a latency (each naming ``actuators[k]...``).
    UnknownNameError
        An input name that the model does not have (also a KeyError).
    """
    checks.instance(lin, "lin", LinearModel, "a LinearModel (tc.linearize)")
    inputs = checks.names(inputs, "inputs", lin.input_names, what="input")
    limits = checked_limits(limits)
    limits.check("lqr", ("bounds",))
    if sample_time is not None:
        sample_time = sample_time_within_orbit(sample_time, lin)
    sub = lin.select_inputs(list(inputs))
    low, high = limits.input_bounds(sub.input_names)
    model, q, r, _ = planned_weights(sub, actuators, weights)
    actuated = model if isinstance(model, ActuatedModel) else None
    modes = modal_analysis(sub)
    unreachable = [m for m in modes if not m.controllable]
    unreachable_unstable(inputs, unreachable)
    if len(unreachable) == len(modes):
        raise InputError("inputs", f"{list(inputs)} reach no mode of the model: nothing to control with them")
    basis = _reachable_basis(sub, modes)
    if actuated is not None:  # every actuator state is reached by its command; its force moves reachable modes only
        basis = scipy.linalg.block_diag(basis, np.eye(model.A.shape[0] - sub.A.shape[0]))
    a_r, b_r, q_r = basis.T @ model.A @ basis, basis.T @ model.B, basis.T @ q @ basis
    q_r = 0.5 * (q_r + q_r.T)  # exact symmetry for the Riccati solver
    if sample_time is None:
        k_r, _, _ = control.lqr(a_r, b_r, q_r, r)
    else:
        discrete = control.c2d(control.ss(a_r, b_r, np.eye(a_r.shape[0]), 0), sample_time, method="zoh")
        k_r, _, _ = control.dlqr(discrete.A, discrete.B, q_r * sample_time, r * sample_time)
    design = LQRDesign(sub, np.asarray(k_r) @ basis.T, q, r, modes, unreachable, sample_time, low, high, actuated)
    return LQRController(design) if sample_time is None else SampledLQRController(design)


class LQRController(ContinuousController):
    """u = clip(u0 - K (x - x0), low, high) on ``inputs``, integrated inside the simulator's DAE."""

    def __init__(self, design: LQRDesign):
        self.design = design
        self.input_names = design.lin.input_names
        self.state_names = design.designed_on.state_names
        self.actuators = design.actuators

    def structure(self) -> tuple:
        return ("lqr", self.input_names, self.design.K.shape)

    def parameters(self) -> np.ndarray:
        design = self.design
        return np.concatenate([design.K.ravel(order="F"), design.designed_on.state, design.lin.inputs, design.low, design.high])

    def law(self, model: Model, x: ca.SX, t: ca.SX, p: ca.SX) -> ca.SX:
        m, n = self.design.K.shape
        gain = ca.reshape(p[: m * n], m, n)
        offset = m * n
        x0, u0 = p[offset : offset + n], p[offset + n : offset + n + m]
        low, high = p[offset + n + m : offset + n + 2 * m], p[offset + n + 2 * m : offset + n + 3 * m]
        return ca.fmin(ca.fmax(u0 - ca.mtimes(gain, x - x0), low), high)


class SampledLQRController(SampledController):
    """The discrete design held by a zero-order hold: computed every ``sample_time`` seconds."""

    def __init__(self, design: LQRDesign):
        self.design = design
        self.input_names = design.lin.input_names
        self.state_names = design.designed_on.state_names
        self.actuators = design.actuators
        self.sample_time = float(design.sample_time)  # type: ignore[arg-type]

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        return self.design.inputs_at(x)
