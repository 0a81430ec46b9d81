"""LQR design on the Eq. (31) model (python-control) and its use in the nonlinear loop.

``design_lqr(lin, inputs=[...], weights={...})`` picks the inputs by name (``tension_j`` for
tension-controlled tethers, ``thrust_i_x|y|z``), checks which modes those inputs can reach (modal
PBH test, ``tethercontrol.modal``) and designs on the reachable subspace only: modes the inputs cannot
move (e.g. out-of-plane librations under reel tension alone) are named in ``design.unreachable`` and
keep their open-loop eigenvalues; if one of them is unstable the design stops with
:class:`NotStabilizableError` instead of failing inside the Riccati solver.

The controller acts on deviations from the operating point, u = u0 - K (x - x0), and is saturated in
the nonlinear loop: reel tension between ``tension_floor`` and ``tension_ceiling`` [N], each thrust
component within +/- ``thrust_limit`` [N].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import control
import numpy as np
import scipy.linalg

from tethercontrol.linear import LinearModel
from tethercontrol.modal import ModalResult, Mode, modal_analysis
from tethercontrol.model import Model
from tethercontrol.simulate import ContinuousController, SampledController

ANGLE_SCALE = 0.01  # rad: default state weight 1/scale^2 for angles
LENGTH_SCALE = 1.0  # m: for lengths and modal amplitudes
LENGTH_RATE_SCALE = 0.1  # m/s: reel speed
TENSION_SCALE = 10.0  # N: default input weight 1/scale^2 for reel tensions
THRUST_SCALE = 1.0  # N


class NotStabilizableError(ValueError):
    """An unstable mode cannot be reached by the chosen inputs."""


@dataclass(frozen=True)
class Saturation:
    """Input limits in the nonlinear loop [N]. ``None`` leaves a side open."""

    tension_floor: float | None = 0.0
    tension_ceiling: float | None = None
    thrust_limit: float | None = None

    def bounds(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        low, high = np.full(len(names), -np.inf), np.full(len(names), np.inf)
        for k, name in enumerate(names):
            if name.startswith("tension_"):
                low[k] = -np.inf if self.tension_floor is None else self.tension_floor
                high[k] = np.inf if self.tension_ceiling is None else self.tension_ceiling
            elif self.thrust_limit is not None:
                low[k], high[k] = -self.thrust_limit, self.thrust_limit
        return low, high


def default_weights(lin: LinearModel, names: Sequence[str]) -> np.ndarray:
    """Bryson-style diagonal: 1/(0.01 rad)^2 for angles, 1/(1 m)^2 for lengths and modal amplitudes,
    angle rates as a 0.01 rad swing at the orbital rate, reel speeds 1/(0.1 m/s)^2. Elastic rates get
    no weight of their own (their modes are 20-5000 times faster than the orbit: an orbital-rate scale
    would demand needlessly fast, saturating control; the same holds for a reel, whose length
    coordinate carries only the tether's own inertia)."""
    weights = []
    for name in names:
        base = name.removesuffix("_dot")
        kind = base.split("_")[0]
        scale = ANGLE_SCALE if kind in ("theta", "phi") else LENGTH_SCALE
        if name.endswith("_dot"):
            if kind in ("xi", "eta", "nu"):
                weights.append(0.0)
                continue
            scale = LENGTH_RATE_SCALE if kind == "length" else scale * lin.orbital_rate
        weights.append(1.0 / scale**2)
    return np.array(weights)


def _diagonal(names: Sequence[str], defaults: np.ndarray, overrides: Mapping[str, float] | None, what: str) -> np.ndarray:
    values = defaults.copy()
    for name, value in (overrides or {}).items():
        if name not in names:
            raise KeyError(f"{what}: unknown name {name!r}; known: {', '.join(names)}")
        if not value >= 0:
            raise ValueError(f"{what}[{name!r}]: must be >= 0 (got {value})")
        values[list(names).index(name)] = value
    return np.diag(values)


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
    """An LQR gain on the selected inputs: ``K`` (inputs x states), ``Q``, ``R``, the model ``lin``
    restricted to the inputs, the open-loop ``modes`` with reachability, the ``unreachable`` ones,
    and ``sample_time`` for a discrete (ZOH) design."""

    lin: LinearModel
    K: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    modes: ModalResult
    unreachable: list[Mode]
    sample_time: float | None = None
    saturation: Saturation = field(default_factory=Saturation)

    @property
    def closed_loop(self) -> LinearModel:
        """The linear closed loop dx' = (A - B K) dx as a LinearModel (for modal_analysis)."""
        lin = self.lin
        return LinearModel(
            lin.A - lin.B @ self.K, lin.B, lin.C, lin.D, lin.state_names, lin.input_names, lin.output_names,
            lin.orbital_rate, lin.x0, lin.u0, lin.t0, lin.damping_coefficient, lin.model, lin.equilibrium,
        )  # fmt: skip

    def closed_loop_modes(self) -> ModalResult:
        return modal_analysis(self.closed_loop)

    def controller(self, saturation: Saturation | None = None) -> LQRController | SampledLQRController:
        """The feedback for ``tc.simulate``: continuous, or sampled (ZOH) for a discrete design."""
        saturation = self.saturation if saturation is None else saturation
        if self.sample_time is None:
            return LQRController(self, saturation)
        return SampledLQRController(self, saturation)


def design_lqr(
    lin: LinearModel,
    inputs: Sequence[str],
    weights: Mapping[str, float] | None = None,
    input_weights: Mapping[str, float] | None = None,
    *,
    sample_time: float | None = None,
    saturation: Saturation | None = None,
) -> LQRDesign:
    """LQR on ``lin`` for the named ``inputs``; ``weights`` by state name override the defaults.

    ``sample_time`` [s] gives a discrete design (control.dlqr on the zero-order-hold model).
    """
    if not inputs:
        raise ValueError("inputs: choose at least one input, e.g. ['tension_2'] or ['thrust_1_x']")
    sub = lin.select_inputs(list(inputs))
    q = _diagonal(sub.state_names, default_weights(sub, sub.state_names), weights, "weights")
    r_defaults = np.array([1.0 / (TENSION_SCALE if n.startswith("tension_") else THRUST_SCALE) ** 2 for n in sub.input_names])
    r = _diagonal(sub.input_names, r_defaults, input_weights, "input_weights")
    modes = modal_analysis(sub)
    unreachable = [m for m in modes if not m.controllable]
    unstable = [m for m in unreachable if m.eigenvalue.real > 1e-9 * max(1.0, abs(m.eigenvalue))]
    if unstable:
        names = "; ".join(f"mode {m.index} ({m.kind}, tether {m.tether}, lambda/Omega = {m.eigenvalue:.4g})" for m in unstable)
        raise NotStabilizableError(f"inputs {list(inputs)} cannot reach unstable modes: {names}")
    basis = _reachable_basis(sub, modes)
    a_r, b_r, q_r = basis.T @ sub.A @ basis, basis.T @ sub.B, basis.T @ q @ basis
    q_r = 0.5 * (q_r + q_r.T)  # exact symmetry for the Riccati solver
    if sample_time is None:
        k_r, _, _ = control.lqr(a_r, b_r, q_r, r)
    else:
        if not sample_time > 0:
            raise ValueError(f"sample_time: must be positive (got {sample_time})")
        discrete = control.c2d(control.ss(a_r, b_r, np.eye(a_r.shape[0]), 0), sample_time, method="zoh")
        k_r, _, _ = control.dlqr(discrete.A, discrete.B, q_r * sample_time, r * sample_time)
    gain = np.asarray(k_r) @ basis.T
    return LQRDesign(sub, gain, q, r, modes, unreachable, sample_time, saturation or Saturation())


def _full_input_map(design: LQRDesign, model: Model) -> np.ndarray:
    """Rows of the model's input vector that the design's inputs occupy."""
    return np.array([model.input_names.index(n) for n in design.lin.input_names])


class LQRController(ContinuousController):
    """u = sat(u0 - K (x - x0)), integrated inside the simulator's DAE. K, x0, u0 and the limits are
    DAE parameters, so every design on the same inputs shares one compiled DAE."""

    def __init__(self, design: LQRDesign, saturation: Saturation):
        self.design = design
        self.saturation = saturation

    def structure(self) -> tuple:
        return ("lqr", self.design.lin.input_names, self.design.K.shape)

    def parameters(self) -> np.ndarray:
        design = self.design
        low, high = self.saturation.bounds(design.lin.input_names)
        return np.concatenate([design.K.ravel(order="F"), design.lin.x0, design.lin.u0, low, high])

    def law(self, model: Model, x: ca.SX, t: ca.SX, p: ca.SX) -> ca.SX:
        m, n = self.design.K.shape
        gain = ca.reshape(p[: m * n], m, n)
        offset = m * n
        x0, u0 = p[offset : offset + n], p[offset + n : offset + n + m]
        low, high = p[offset + n + m : offset + n + 2 * m], p[offset + n + 2 * m : offset + n + 3 * m]
        clipped = ca.fmin(ca.fmax(u0 - ca.mtimes(gain, x - x0), low), high)
        full = ca.SX.zeros(model.n_u)
        for k, row in enumerate(_full_input_map(self.design, model)):
            full[row] = clipped[k] - u0[k]  # the simulator adds the nominal input u0 itself
        return full


class SampledLQRController(SampledController):
    """The discrete design held by a zero-order hold: computed every ``sample_time`` seconds."""

    def __init__(self, design: LQRDesign, saturation: Saturation):
        self.design = design
        self.saturation = saturation
        self.sample_time = float(design.sample_time)  # type: ignore[arg-type]
        self._rows: np.ndarray | None = None

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        design = self.design
        model = design.lin.model
        if self._rows is None:
            self._rows = _full_input_map(design, model)
        low, high = self.saturation.bounds(design.lin.input_names)
        u = np.clip(design.lin.u0 - design.K @ (x - design.lin.x0), low, high)
        full = np.zeros(model.n_u)
        full[self._rows] = u - design.lin.u0
        return full
