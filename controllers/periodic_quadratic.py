"""Periodic LQR about a periodic solution on an elliptic orbit.

Built like every family (``tethercontrol.controllers``)::

    controller = tc.controllers.periodic_lqr(orbit, inputs, weights={...}, limits=Limits(...), samples=120)

with ``orbit`` a :class:`~tethercontrol.analysis.periodic_results.PeriodicOrbit` (``tc.periodic_orbit``). On an
eccentric orbit the linearisation about the periodic solution x_p(t) is time-periodic, so the gain is too: one K_k
per hold interval, N = ``samples`` intervals of h = T / N per orbit, from the periodic discrete Riccati equation on
the exact zero-order-hold transitions dx_{k+1} = A_k dx_k + B_k du_k about x_p (``tethercontrol.analysis.flowmap``).
``weights``: the defaults of ``controllers.lqr`` (Bryson's rule,
:func:`~tethercontrol.controllers.linear_quadratic.default_weights` of the circular orbit's model) overridden by
name, times h as for its sampled designs. The closed loop's multipliers are the eigenvalues of
(A_{N-1} - B_{N-1} K_{N-1}) ... (A_0 - B_0 K_0): exact for the sampled-data loop, not an approximation of a
continuous one. ``PeriodicLQRController``, the thin sampled controller, returns the absolute inputs
u = clip(u_0 - K_k (x - x_p(t_k)), low, high), k = round(t / h) mod N, with u_0 the nominal inputs the periodic
solution holds for and the bounds of ``limits`` (only ``bounds``; default: reel tensions >= 0).
How the Riccati equation is solved, and why the discrete form: docs/decisions.md, "Periodic LQR: the lifted
discrete Riccati equation, not the periodic Riccati ODE".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.equilibrium import reference_equilibrium
from tethercontrol.analysis.floquet import STABILITY_MARGIN, FloquetResult, floquet
from tethercontrol.analysis.floquet import _multipliers as orbit_multipliers
from tethercontrol.analysis.linear import linearize
from tethercontrol.analysis.periodic_results import PeriodicOrbit
from tethercontrol.controllers.limits import Limits, checked_limits, weights_and_bounds
from tethercontrol.controllers.linear_quadratic import NotStabilizableError, quadratic_weights
from tethercontrol.sim.contract import SampledController

PERIODICITY_TOLERANCE = 1e-8  # one backward sweep must return to the lifted P_0 (relative)


class PeriodicRiccatiError(ValueError):
    """The periodic Riccati iteration did not converge (the inputs cannot stabilise the orbit)."""


@dataclass
class PeriodicLQRDesign:
    """The periodic gain on ``input_names``: ``gains[k]`` (inputs x states, SI) applied over hold
    interval k of ``sample_time`` [s], the periodic ``references`` x_p(t_k) [SI], the transition
    matrices ``transitions`` A_k and ``input_transitions`` B_k [per N], the weights ``Q`` and ``R``,
    the Riccati solution ``riccati`` P_k, the input bounds ``low`` and ``high`` [N] and the
    closed-loop ``multipliers``."""

    orbit: PeriodicOrbit
    input_names: tuple[str, ...]
    sample_time: float
    gains: np.ndarray
    references: np.ndarray
    transitions: np.ndarray
    input_transitions: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    riccati: np.ndarray
    low: np.ndarray
    high: np.ndarray

    @property
    def samples(self) -> int:
        return len(self.gains)

    @property
    def closed_loop_monodromy(self) -> np.ndarray:
        product = np.eye(self.transitions.shape[1])
        for a, b, k in zip(self.transitions, self.input_transitions, self.gains, strict=True):
            product = (a - b @ k) @ product
        return product

    @property
    def open_loop_monodromy(self) -> np.ndarray:
        product = np.eye(self.transitions.shape[1])
        for a in self.transitions:
            product = a @ product
        return product

    @property
    def multipliers(self) -> np.ndarray:
        """Closed-loop Floquet multipliers, largest modulus first."""
        values = np.linalg.eigvals(self.closed_loop_monodromy)
        return values[np.argsort(-np.abs(values))]

    def closed_loop_floquet(self) -> FloquetResult:
        """Floquet analysis of the sampled closed loop: its multipliers with their kinds (the
        libration amplitudes are the periodic solution's)."""
        return floquet(dataclasses.replace(self.orbit, monodromy=self.closed_loop_monodromy))

    def reference(self, t: float) -> np.ndarray:
        """x_p at the hold instant nearest t [s] (periodic)."""
        return self.references[self.index(t)]

    def index(self, t: float) -> int:
        return int(round(t / self.sample_time)) % self.samples

    def to_dict(self) -> dict:
        """JSON-ready: ``system`` (name), ``eccentricity``, ``period`` [s], ``sample_time`` [s],
        ``samples``, ``state_names``, ``input_names``, ``gains`` (per hold interval, rows: inputs,
        columns: states) [N per state unit], ``references`` x_p(t_k) [SI],
        :func:`~tethercontrol.controllers.limits.weights_and_bounds` (``state_weights``,
        ``input_weights``, ``low``, ``high``) and the closed-loop ``multipliers`` (``real``, ``imag``,
        dimensionless, largest modulus first) with their ``max_modulus``."""
        orbit, multipliers = self.orbit, self.multipliers
        return {
            "system": orbit.model.system.name,
            "eccentricity": float(orbit.eccentricity),
            "period": float(orbit.period),
            "sample_time": float(self.sample_time),
            "samples": self.samples,
            "state_names": list(orbit.state_names),
            "input_names": list(self.input_names),
            "gains": self.gains.tolist(),
            "references": self.references.tolist(),
            **weights_and_bounds(orbit.state_names, self.input_names, self.Q, self.R, self.low, self.high),
            "multipliers": {"real": multipliers.real.tolist(), "imag": multipliers.imag.tolist()},
            "max_modulus": float(np.abs(multipliers).max()),
        }

    def to_dataframe(self):
        """The periodic gain as a table: one row per hold interval and input, indexed by (``t``, the
        interval's start [s], ``input``), one column per state [N per state unit]."""
        import pandas as pd

        starts = np.arange(self.samples) * self.sample_time
        index = pd.MultiIndex.from_product([starts, list(self.input_names)], names=["t", "input"])
        return pd.DataFrame(self.gains.reshape(-1, self.gains.shape[2]), index=index, columns=list(self.orbit.state_names))

    def plot(self):
        """A matplotlib Figure: the open-loop and closed-loop Floquet multipliers on the unit circle."""
        from tethercontrol.analysis.plotting import unit_circle_figure

        multipliers = {"open loop": np.linalg.eigvals(self.open_loop_monodromy), "closed loop": self.multipliers}
        return unit_circle_figure(multipliers, f"{self.orbit.model.system.name}, e = {self.orbit.eccentricity:g}: periodic LQR")


def _transitions(orbit: PeriodicOrbit, inputs: list[int], samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x_p(t_k), A_k and B_k [SI] over the hold intervals of one period."""
    flow = orbit.flow
    span = 2.0 * math.pi / samples
    y = flow.to_scaled(orbit.state)
    references, a, b = [], [], []
    for k in range(samples):
        references.append(flow.to_si(y))
        y_next, sens, input_sens = flow.sensitivities(y, inputs=tuple(inputs), start=k * span, span=span)
        a.append(flow.sensitivity_to_si(sens))
        b.append(flow.scale[:, None] * input_sens)
        y = y_next
    return np.array(references), np.array(a), np.array(b)


def _lifted(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, ...]:
    """The one-period lifted problem: x_N = Phi x_0 + Gamma U (U = [u_0; ...; u_{N-1}]) and the stage
    cost sum_k x_k' Q x_k + u_k' R u_k = x_0' Qbar x_0 + 2 x_0' Sbar U + U' Rbar U."""
    samples, size, inputs = b.shape
    transition = np.eye(size)  # x_k = transition x_0 + response U
    response = np.zeros((size, samples * inputs))
    q_bar = np.zeros((size, size))
    s_bar = np.zeros((size, samples * inputs))
    r_bar = np.kron(np.eye(samples), r)
    for k in range(samples):
        q_bar += transition.T @ q @ transition
        s_bar += transition.T @ q @ response
        r_bar += response.T @ q @ response
        response = a[k] @ response
        response[:, k * inputs : (k + 1) * inputs] += b[k]
        transition = a[k] @ transition
    return transition, response, q_bar, s_bar, 0.5 * (r_bar + r_bar.T)


def _periodic_riccati(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P_k, K_k) of the periodic discrete Riccati equation (docs/decisions.md, "Periodic LQR"): P_0 from the
    algebraic Riccati equation of the lifted problem, then one backward sweep from P_N = P_0."""
    import scipy.linalg

    phi, gamma, q_bar, s_bar, r_bar = _lifted(a, b, q, r)
    try:
        start = scipy.linalg.solve_discrete_are(phi, gamma, 0.5 * (q_bar + q_bar.T), r_bar, s=s_bar)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise PeriodicRiccatiError(f"periodic Riccati equation: no stabilising solution ({exc})") from None
    samples = len(a)
    riccati = np.zeros((samples, *q.shape))
    gains = np.zeros((samples, b.shape[2], q.shape[0]))
    p_next = start
    for k in reversed(range(samples)):
        pa, pb = p_next @ a[k], p_next @ b[k]
        gains[k] = np.linalg.solve(r + b[k].T @ pb, pb.T @ a[k])
        p = q + a[k].T @ pa - (a[k].T @ pb) @ gains[k]
        p_next = riccati[k] = 0.5 * (p + p.T)
    mismatch = np.abs(riccati[0] - start).max() / np.abs(start).max()
    if mismatch > PERIODICITY_TOLERANCE:
        raise PeriodicRiccatiError(f"periodic Riccati equation: one sweep from the lifted solution misses P_0 by {mismatch:.1e}")
    return riccati, gains


REACHABLE = 1e-8  # largest |w' Gamma| / (|w| max|B_k|) below this: the inputs do not reach the multiplier (left eigenvector w)


def _require_reachable(orbit: PeriodicOrbit, inputs: Sequence[str], a: np.ndarray, b: np.ndarray) -> None:
    """Raise NotStabilizableError naming every open-loop multiplier outside the unit circle that the
    inputs cannot move: the PBH test on the one-period lifted pair (Phi, Gamma), w' Gamma = 0 for the
    left eigenvector w of Phi (Gamma's block for u_j is A_{N-1} ... A_{j+1} B_j); kinds as in the
    Floquet analysis."""
    import scipy.linalg

    phi = a[0] if len(a) == 1 else np.linalg.multi_dot(list(reversed(a)))
    values, left = scipy.linalg.eig(phi, left=True, right=False)
    input_scale = max(float(np.abs(b).max()), np.finfo(float).tiny)
    unreachable = []
    for k in np.flatnonzero(np.abs(values) > 1.0 + STABILITY_MARGIN):
        row = left[:, k].conj() / np.linalg.norm(left[:, k])
        reach = 0.0
        for j in reversed(range(len(a))):
            reach = max(reach, float(np.abs(row @ b[j]).max()))
            row = row @ a[j]
        if reach <= REACHABLE * input_scale:
            unreachable.append(values[k])
    if unreachable:
        named = orbit_multipliers(orbit)
        found = [min(named, key=lambda m, v=value: abs(m.value - v)) for value in unreachable]
        names = "; ".join(f"mu = {m.value:.6g} (|mu| = {m.modulus:.6g}, {m.kind}, tether {m.tether})" for m in found)
        raise NotStabilizableError(f"{list(inputs)} cannot reach unstable multipliers: {names}")


def periodic_lqr(
    orbit: PeriodicOrbit,
    inputs: Sequence[str],
    *,
    weights: Mapping[str, float] | None = None,
    limits: Limits | None = None,
    samples: int = 120,
) -> PeriodicLQRController:
    """Periodic LQR (module docstring) about a periodic solution.

    Parameters
    ----------
    orbit
        The periodic solution (``tc.periodic_orbit``).
    inputs
        The model inputs the controller sets, by name (``tension_j``, ``thrust_i_x|y|z``).
    weights
        Diagonal Q and R entries by state or input name, overriding the defaults of
        ``controllers.lqr``.
    limits
        Only ``bounds`` (clipped) [N]; default: reel tensions >= 0. Any other limit is refused.
    samples
        Hold intervals per orbit period (h = T / samples).

    Returns
    -------
    PeriodicLQRController
        A sampled controller for ``tc.simulate(..., controller=...)``; ``controller.design`` is the
        :class:`PeriodicLQRDesign`.

    Raises
    ------
    NotStabilizableError
        A multiplier outside the unit circle that the inputs cannot reach (named with its kind).
    PeriodicRiccatiError
        No stabilising periodic gain exists for these inputs.
    InputError
        ``orbit`` not a PeriodicOrbit, no inputs or one named twice, a limit it cannot hold, a bad
        weight or number of samples.
    UnknownNameError
        An input name that the model does not have (also a KeyError).
    """
    checks.instance(orbit, "orbit", PeriodicOrbit, "a PeriodicOrbit (tc.periodic_orbit(system)), not a system or model")
    model = orbit.model
    inputs = checks.names(inputs, "inputs", model.input_names, what="input")
    samples = checks.integer(samples, "samples", 2)
    limits = checked_limits(limits)
    limits.check("periodic_lqr", ("bounds",))
    # The circular orbit's linear model gives the weights' scales (its orbital rate) and checks the names.
    reference = linearize(*reference_equilibrium(model)).select_inputs(list(inputs))
    low, high = limits.input_bounds(reference.input_names)
    q, r, _ = quadratic_weights(reference, weights)
    sample_time = orbit.period / samples
    indices = [model.input_names.index(name) for name in inputs]
    references, a, b = _transitions(orbit, indices, samples)
    _require_reachable(orbit, inputs, a, b)
    riccati, gains = _periodic_riccati(a, b, q * sample_time, r * sample_time)
    design = PeriodicLQRDesign(orbit, tuple(inputs), sample_time, gains, references, a, b, q, r, riccati, low, high)
    return PeriodicLQRController(design)


class PeriodicLQRController(SampledController):
    """The periodic gain under a zero-order hold: every ``sample_time`` s, the absolute inputs
    u = clip(u_0 - K_k (x - x_p(t_k)), low, high) on ``inputs`` (module docstring)."""

    def __init__(self, design: PeriodicLQRDesign):
        self.design = design
        self.input_names = design.input_names
        self.sample_time = design.sample_time
        model = design.orbit.model
        self.state_names = model.state_names
        self._nominal = design.orbit.inputs[[model.input_names.index(name) for name in design.input_names]]

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        design = self.design
        k = design.index(t)
        return np.clip(self._nominal - design.gains[k] @ (x - design.references[k]), design.low, design.high)
