"""The design model's state (q, q') of a bead state, by the design model's own kinematics.

The assumed-mode model puts the material point at s of tether j at r_t(q; s) (orbital frame,
docs/model.md, Kinematics; ``Model.functions.tether_point``), which is what :mod:`truth.initial`
places the beads at. The inverse used here: with rho_n the bead nodes' positions in the orbital frame
of their centre of mass and rho_n' their velocities relative to that frame (``frames.orbital_frame``),
q minimises sum_j sum_n m_n |(r_t(q; s_n) - r_t(q; 0)) - (rho_n - rho_body j)|^2 over every node n of
tether j (positions relative to the tether's lower body, so the translation drops out; m_n the node's
mass), solved by Gauss-Newton on the exact Jacobian from the stationkeeping equilibrium; q' is the
weighted linear least-squares solution of the same residual's rates, J q' = rho_n' - rho_body j'. A
state that the design model can represent (the beads placed by :mod:`truth.initial`) comes back to
round-off; for any other the result is its projection on the design model's shapes in the mass
(kinetic-energy) metric. A reeled chain gives each node's material coordinate s at the time, its
rate along the tether, and the length coordinates the beads fix (``reeled_plant.ReeledPlant``).
The weights keep the beads' vibrations that the design model's shapes
cannot represent out of the librations and their rates: with equal weights a light bead counted as
much as an end body, and an LQR fed the result diverged around 2 or more beads per tether
(docs/truth-model.md, "Thrust and controllers in the loop"). Units: m, rad, m/s, rad/s.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from tethercontrol.errors import SolverError
from tethercontrol.model.plant import Model
from tethercontrol.truth.chain import BeadChain
from tethercontrol.truth.frames import centre_of_mass, orbital_frame

MAX_ITERATIONS = 20
STEP_TOLERANCE = 1e-9  # Gauss-Newton stops at a step below this times max(1, |q|) [m, rad]


@functools.cache
def _residual_function(functions, counts: tuple[int, ...]) -> tuple[ca.Function, ca.Function]:
    """(q, t, s, p) -> (relative points, their Jacobian by q), stacked over the tethers' nodes (3 per
    node; ``counts`` nodes per tether, s their material coordinates), and (q, t, s, s', p) -> (the
    Jacobian by q, the points' rate along t and s at fixed q)."""
    q = ca.MX.sym("q", functions.assembly.n_q)
    p = ca.MX.sym("p", len(functions.parameter_names))
    t, s = ca.MX.sym("t"), ca.MX.sym("s", sum(counts))
    parts, offset = [], 0
    for j, count in enumerate(counts):
        base = functions.tether_point(q, t, 0.0, p)[:, j]
        for k in range(count):
            parts.append(functions.tether_point(q, t, s[offset + k], p)[:, j] - base)
        offset += count
    points = ca.vertcat(*parts)
    jacobian = ca.jacobian(points, q)
    s_rate = ca.MX.sym("s_rate", sum(counts))
    drift = ca.jtimes(points, ca.vertcat(t, s), ca.vertcat(1.0, s_rate))
    return (
        ca.Function("design_points", [q, t, s, p], [points, jacobian]),
        ca.Function("design_rates", [q, t, s, s_rate, p], [jacobian, drift]),
    )


def _weights(chain: BeadChain) -> np.ndarray:
    """sqrt(node mass) per residual row (3 per node), stacked like the residual; a held body's node
    weighs as the rest of the system (its ``chain.HELD`` mass would leave the others' rows below
    the least-squares solve's cut-off)."""
    masses = np.array(chain.masses, float)
    held = chain.system.infinite_body
    if held is not None:
        node = chain.body_nodes[held - 1]
        masses[node] = masses.sum() - masses[node]
    parts = []
    for j, s_nodes in enumerate(chain.segment_s):
        low = chain.body_nodes[j]
        parts.append(np.repeat(np.sqrt(masses[low : low + len(s_nodes)]), 3))
    return np.concatenate(parts)


def _relative(chain: BeadChain, values: np.ndarray) -> np.ndarray:
    """Node vectors (nodes, 3) relative to each tether's lower body, stacked like the residual."""
    parts = []
    for j, s_nodes in enumerate(chain.segment_s):
        low = chain.body_nodes[j]
        parts.append(values[low : low + len(s_nodes)] - values[low])
    return np.concatenate(parts).ravel()


def orbital_states(chain: BeadChain, r: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Node positions [m] and velocities relative to the orbital frame [m/s] (nodes, 3), in that
    frame, from inertial node states r, v (nodes, 3) (``frames``: the frame of their centre of mass)."""
    position, velocity = centre_of_mass(chain.masses, r, v)
    frame, rate = orbital_frame(position, velocity)
    rho = r - position
    rho_dot = v - velocity - np.cross(rate * frame[:, 2], rho)
    return rho @ frame, rho_dot @ frame


def design_state(
    model: Model,
    chain: BeadChain,
    r: np.ndarray,
    v: np.ndarray,
    guess: np.ndarray | None = None,
    *,
    t: float = 0.0,
    s: list[np.ndarray] | None = None,
    s_rate: list[np.ndarray] | None = None,
    held: dict[int, tuple[float, float]] | None = None,
) -> np.ndarray:
    """x = [q; q'] of ``model`` (its coordinate order) for inertial bead states r, v (nodes, 3)
    (module docstring); ``guess`` is a first q (default: the stationkeeping equilibrium's).

    A reeled chain (``truth.reeled_run``) gives the time ``t`` [s], the material coordinates ``s``
    of every tether's nodes from body j to body j + 1 (default ``chain.segment_s``) and their rates
    ``s_rate`` [1/s] (material moving along a reeled tether; default 0), and ``held``: coordinates
    (by index) whose value and rate the beads fix (a reel's length), the others fitted."""
    s = chain.segment_s if s is None else s
    evaluate, rates_at = _residual_function(model.functions, tuple(len(nodes) for nodes in s))
    s_vector = np.concatenate(s)
    rates = np.zeros_like(s_vector) if s_rate is None else np.concatenate(s_rate)
    rho, rho_dot = orbital_states(chain, np.asarray(r, float), np.asarray(v, float))
    target, target_rate = _relative(chain, rho), _relative(chain, rho_dot)
    if guess is None:
        from tethercontrol.analysis.equilibrium import equilibrium

        guess = equilibrium(model).state[: model.n_q]
    held = held or {}
    free = np.array([k for k in range(model.n_q) if k not in held], int)
    q, weights = np.array(guess, float), _weights(chain)
    for k, (value, _) in held.items():
        q[k] = value
    for _ in range(MAX_ITERATIONS):
        points, jacobian = (np.array(value) for value in evaluate(q, t, s_vector, model.p))
        step = np.linalg.lstsq(weights[:, None] * jacobian[:, free], weights * (target - points.ravel()), rcond=None)[0]
        q[free] += step
        # Inertial positions (|r| ~ 7e6 m) carry ~1e-9 m of round-off: a step below STEP_TOLERANCE is noise.
        if np.max(np.abs(step)) < STEP_TOLERANCE * max(1.0, float(np.max(np.abs(q)))):
            break
    else:
        raise SolverError(
            f"design_state: Gauss-Newton did not converge in {MAX_ITERATIONS} iterations (last step {np.max(np.abs(step)):.3e})"
        )
    jacobian, drift = (np.array(value) for value in rates_at(q, t, s_vector, rates, model.p))
    qdot = np.zeros(model.n_q)
    for k, (_, rate) in held.items():
        qdot[k] = rate
    # rho' = J q' + dr/dt + dr/ds s': what the free rates must supply
    rest = target_rate - drift.ravel() - jacobian @ qdot
    qdot[free] = np.linalg.lstsq(weights[:, None] * jacobian[:, free], weights * rest, rcond=None)[0]
    return np.concatenate([q, qdot])
