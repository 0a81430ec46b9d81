"""Initial bead states from the assumed-mode model's configuration.

A bead at unstretched coordinate s = x / l of tether j starts where the assumed-mode model puts that
material point, r_t(s) = R_j + (s l + X . xi) e1 + (Y . eta) e2 + (Z . nu) e3 (docs/model.md), with
that point's velocity relative to the orbital frame (its time derivative along q', at fixed s); the
bodies are the points s = 0 and 1. Those orbital-frame states are placed on the orbit by
:func:`frames.to_inertial`: the chain's centre of mass at the Keplerian position and velocity of the
system's orbit at t = 0, the orbital frame turning at the orbit's rate.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from tethercontrol.model.plant import Model
from tethercontrol.truth.chain import BeadChain
from tethercontrol.truth.frames import orbit_state, to_inertial


@functools.cache
def _point_and_rate(functions) -> ca.Function:
    """(q, q', s, p) -> (points, rates), 3 x tethers each: the material point at s of every tether in
    the orbital frame [m] and its velocity relative to that frame [m/s] (fixed lengths: no time)."""
    q = ca.MX.sym("q", functions.assembly.n_q)
    qdot = ca.MX.sym("qdot", functions.assembly.n_q)
    s, p = ca.MX.sym("s"), ca.MX.sym("p", len(functions.parameter_names))
    point = functions.tether_point(q, 0.0, s, p)
    return ca.Function("point_and_rate", [q, qdot, s, p], [point, ca.jtimes(point, q, qdot)])


def orbital_nodes(model: Model, chain: BeadChain, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Node positions [m] and velocities relative to the orbital frame [m/s] (nodes, 3) for the
    assumed-mode state (q, q') of ``model`` (module docstring)."""
    evaluate = _point_and_rate(model.functions)
    positions, rates = [], []
    for j, s_nodes in enumerate(chain.segment_s):
        mapped = evaluate.map(len(s_nodes))
        count = len(s_nodes)
        point, rate = mapped(
            np.tile(q[:, None], count), np.tile(qdot[:, None], count), s_nodes[None, :], np.tile(model.p[:, None], count)
        )
        first = 0 if j == 0 else 1  # a body is the last node of the tether below it
        positions.append(_column(point, j, chain.system.n_tethers, count)[first:])
        rates.append(_column(rate, j, chain.system.n_tethers, count)[first:])
    return np.vstack(positions), np.vstack(rates)


def _column(values: ca.DM, tether: int, n_tethers: int, count: int) -> np.ndarray:
    """Tether ``tether``'s 3-vectors from a mapped 3 x (n_tethers * count) result, (count, 3)."""
    return np.array(values).reshape(3, count, n_tethers)[:, :, tether].T


def initial_state(model: Model, chain: BeadChain, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """The inertial bead state x = [r; v] (node-major, m and m/s) at t = 0 for the assumed-mode state
    (q, q') (module docstring)."""
    rho, rho_dot = orbital_nodes(model, chain, q, qdot)
    position, velocity = orbit_state(chain.system.orbit)
    r, v = to_inertial(chain.masses, rho, rho_dot, position, velocity)
    return np.concatenate([r.ravel(), v.ravel()])
