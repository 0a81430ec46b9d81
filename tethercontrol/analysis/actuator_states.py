"""The Eq. (31) model with its actuators' states: commands in, the forces the plant sees as states.

Each actuator is a linear element from its command u_c to its force u, xi' = F xi + G u_c, u = H xi
(:func:`element`: a lag, F = -omega, G = omega, H = 1; an acceleration limit adds the force's rate,
the second-order element w'' = k (omega (u_c - w) - w'), k = RATE_LOOP omega; a latency its
first-order Pade state). With the plant dx' = A dx + B du, the model with actuator states is

    d/dt [dx; dxi] = [[A, B_l H], [0, F]] [dx; dxi] + [[B_d], [G S_l]] du_c

(l: the lagged inputs' columns, d: the others, whose command is their force; S_l picks the lagged
commands). :func:`with_actuator_states` orders xi as the simulator's DAE does (``sim/actuation.py``):
every force w (``force_<input>``), then the rates r of those with an acceleration limit
(``force_<input>_dot``), so a controller designed on it reads the DAE's own states. Its operating
point has each force at the input's operating value and each rate at 0. A latency has no state in
the simulator (it is a delay of the held commands): it is refused here, and only
``actuation.actuated_loop`` (a check, not a design) takes its Pade state. Units: SI, rad/s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from tethercontrol.analysis.linear import LinearModel
from tethercontrol.errors import InputError
from tethercontrol.system.actuator_declarations import RATE_LOOP, Actuator, checked_actuators


def element(actuators: Sequence[Actuator]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F, G, H) of the actuators' linear elements side by side, xi' = F xi + G du_c, du = H xi
    (module docstring): per actuator its force, then its rate (an acceleration limit), then its
    Pade state (a latency: y = 2 p - du_c, p' = (2 / L) (du_c - p), the element sees y)."""
    blocks = []
    for a in actuators:
        omega, lag = a.bandwidth, a.latency
        if a.acceleration_limit is None:  # w' = omega (y - w)
            f, g, h = np.array([[-omega]]), np.array([[omega]]), np.array([[1.0]])
        else:  # w' = r, r' = k (omega (y - w) - r)
            k = RATE_LOOP * omega
            f, g, h = np.array([[0.0, 1.0], [-k * omega, -k]]), np.array([[0.0], [k * omega]]), np.array([[1.0, 0.0]])
        if lag > 0.0:
            f = np.block([[f, 2.0 * g], [np.zeros((1, f.shape[0])), np.array([[-2.0 / lag]])]])
            g = np.vstack([-g, [[2.0 / lag]]])
            h = np.hstack([h, [[0.0]]])
        blocks.append((f, g, h))
    if not blocks:
        return np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0))
    return tuple(scipy.linalg.block_diag(*parts) for parts in zip(*blocks, strict=True))  # type: ignore[return-value]


def augmented(lin: LinearModel, actuators: Sequence[Actuator]) -> tuple[np.ndarray, np.ndarray]:
    """(A_a, B_a) of the module docstring for ``actuators`` on inputs of ``lin``, their states in
    :func:`element`'s order (B_a's columns: ``lin``'s inputs, now commands)."""
    rows = [lin.input_names.index(a.input) for a in actuators]
    f, g, h = element(actuators)
    n, extra = lin.A.shape[0], f.shape[0]
    direct = lin.B.copy()
    direct[:, rows] = 0.0
    a_a = np.block([[lin.A, lin.B[:, rows] @ h], [np.zeros((extra, n)), f]])
    b_a = np.vstack([direct, np.zeros((extra, lin.B.shape[1]))])
    b_a[n:, rows] = g
    return a_a, b_a


def actuator_state_names(actuators: Sequence[Actuator]) -> tuple[str, ...]:
    """The simulator's actuator states by name: ``force_<input>`` of each actuator [N], then
    ``force_<input>_dot`` [N/s] of each with an acceleration limit."""
    forces = [f"force_{a.input}" for a in actuators]
    return (*forces, *(f"force_{a.input}_dot" for a in actuators if a.acceleration_limit is not None))


@dataclass
class ActuatedModel:
    """dz' = A dz + B du_c, z = [x; xi]: ``plant`` with its actuators' states (module docstring).

    Attributes
    ----------
    plant : LinearModel
        The Eq. (31) model whose inputs the actuators drive.
    actuators : tuple of Actuator
        The actuators, in the order of their forces in z.
    A, B : numpy.ndarray
        The matrices; B's columns are ``plant.input_names`` as commands [N].
    state_names : tuple of str
        ``plant.state_names`` then :func:`actuator_state_names`.
    state : numpy.ndarray
        The operating point: the plant's, each force at its input's operating value [N], rates 0.
    """

    plant: LinearModel = field(repr=False)
    actuators: tuple[Actuator, ...]
    A: np.ndarray
    B: np.ndarray
    state_names: tuple[str, ...]
    state: np.ndarray

    @property
    def input_names(self) -> tuple[str, ...]:
        """The commands, one per input of ``plant``."""
        return self.plant.input_names

    @property
    def inputs(self) -> np.ndarray:
        """The operating commands [N] (the plant's operating inputs)."""
        return self.plant.inputs

    @property
    def ss(self):
        """The model as a python-control ``StateSpace`` (outputs: the states), states and inputs named."""
        import control

        names = list(self.state_names)
        return control.ss(self.A, self.B, np.eye(len(names)), 0, states=names, inputs=list(self.input_names), outputs=names)


def with_actuator_states(lin: LinearModel, actuators: Sequence[Actuator]) -> ActuatedModel:
    """``lin`` with the states of ``actuators`` (module docstring).

    Parameters
    ----------
    lin
        The plant's linear model (``tc.linearize``), restricted to the inputs wanted.
    actuators
        At most one per input of ``lin``; lags and acceleration limits (rate limits and impulse bits
        are not linear and are left out).

    Raises
    ------
    InputError
        An actuator on an input ``lin`` does not have or two on one input (``actuators[k].input``),
        or one with a latency (``actuators[k].latency``: it has no state the loop can read).
    """
    chosen = checked_actuators(actuators, lin.input_names, "design")
    for k, a in enumerate(chosen):
        if a.latency > 0.0:
            raise InputError(
                f"actuators[{k}].latency",
                "a latency is a delay of the held commands, not a state: the model with actuator states takes lags and "
                "acceleration limits (design.actuator_check takes a latency's Pade approximation)",
            )
    a_a, b_a = augmented(lin, chosen)
    n = lin.A.shape[0]
    # element's order (per actuator: its force, then its rate) to the simulator's (the forces, then the rates)
    starts = np.cumsum([0] + [1 + (a.acceleration_limit is not None) for a in chosen])[:-1]
    order = [*starts, *(starts[k] + 1 for k, a in enumerate(chosen) if a.acceleration_limit is not None)]
    keep = np.r_[np.arange(n), n + np.array(order, int)]
    forces = [lin.inputs[lin.input_names.index(a.input)] for a in chosen]
    rates = np.zeros(len(order) - len(chosen))
    state = np.concatenate([lin.state, forces, rates])
    names = (*lin.state_names, *actuator_state_names(chosen))
    return ActuatedModel(lin, chosen, a_a[np.ix_(keep, keep)], b_a[keep], names, state)
