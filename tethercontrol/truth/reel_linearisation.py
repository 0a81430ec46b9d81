"""The bead model's linearisation about its relative equilibrium where tension reels hold tethers
(docs/truth-model.md, "Equilibrium and modes of a reeled system").

At the equilibrium every reel is at rest and the chain is the locked one (``truth.equilibrium``). In
a perturbation a reel on its input u0 holds its segment at u0 whatever the segment's length (it pays
out or takes in lambda' = d.d' / (|d| (1 + u0 / EA)), d the segment's chord), the deployer's and the
first bead's masses change with lambda (Eq. 1), and the mass in transit carries its source's
velocity. A = [[0, I], [da/dr, da/dv]] is the exact (CasADi) Jacobian of ``reeling.reel_function``'s
right-hand side in the equilibrium's rotating frame, at u = u0 and the reels' configuration at the
equilibrium (the reel segment one unstretched piece long, as the locked chain's), restricted to the
locked chain's nodes: the beads still stowed sit on their deployer and move with it.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from tethercontrol.truth.chain import BeadChain
from tethercontrol.truth.equilibrium import BeadEquilibrium
from tethercontrol.truth.reeled_chain import ReeledChain
from tethercontrol.truth.reeled_run import reel_key
from tethercontrol.truth.reeling import reel_function, reel_parameters


def reeled_state_matrix(eq: BeadEquilibrium, damping: float = 0.0) -> np.ndarray:
    """A (6 nodes x 6 nodes, the locked chain's nodes of ``eq``) of the chain with its tension reels
    at ``eq`` (module docstring); ``damping`` is c [s] (0: undamped)."""
    reeled = ReeledChain(eq.reeled, eq.chain.beads)
    node_of = locked_nodes(reeled, eq.chain)
    n, n_locked = reeled.n_nodes, eq.chain.n_nodes
    chain = reeled.current_chain()
    held = eq.reel_tensions
    p = np.concatenate(
        [
            chain.parameters(damping, eq.rate, eq.origin),
            reel_parameters(reeled.reels, n, reeled.n_segments),
            np.zeros(3 * reeled.system.n_bodies),  # no thrust
            [held[reel.tether] for reel in reeled.tension_reels],
        ]
    )
    positions = eq.positions[node_of]
    x = np.concatenate([positions.ravel(), np.zeros(3 * n)])
    jacobian = np.array(_jacobian(reel_function(n, *reel_key(reeled)))(x, p))[3 * n :]  # unperturbed, as the equilibrium
    # spread: a locked node's displacement to every reeled node on it; kept: the rows of the nodes out
    spread = np.zeros((3 * n, 3 * n_locked))
    kept = np.zeros((3 * n_locked, 3 * n))
    stowed = {node for reel in reeled.reels for node in reel.nodes[: reel.stowed]}
    for node, locked in enumerate(node_of):
        spread[3 * node : 3 * node + 3, 3 * locked : 3 * locked + 3] = np.eye(3)
        if node not in stowed:
            kept[3 * locked : 3 * locked + 3, 3 * node : 3 * node + 3] = np.eye(3)
    by_position, by_velocity = kept @ jacobian[:, : 3 * n] @ spread, kept @ jacobian[:, 3 * n :] @ spread
    return np.block([[np.zeros((3 * n_locked, 3 * n_locked)), np.eye(3 * n_locked)], [by_position, by_velocity]])


def locked_nodes(reeled: ReeledChain, locked: BeadChain) -> np.ndarray:
    """For every node of ``reeled`` (stowed beads included) the node of the ``locked`` chain it is:
    a stowed bead its deployer's, the others in order along each tether."""
    stowed = {node: reel.deployer for reel in reeled.reels for node in reel.nodes[: reel.stowed]}
    node_of = np.zeros(reeled.n_nodes, int)
    for j in range(reeled.system.n_tethers):
        out = [k for k in range(reeled.body_nodes[j], reeled.body_nodes[j + 1] + 1) if k not in stowed]
        node_of[out] = np.arange(locked.body_nodes[j], locked.body_nodes[j + 1] + 1)
    for node, deployer in stowed.items():
        node_of[node] = node_of[deployer]
    return node_of


@functools.cache
def _jacobian(function: ca.Function) -> ca.Function:
    """(x, p) -> d[v; a]/dx of a chain's ``ode(t, x, z, p, u)`` at t = 0."""
    x, p = ca.SX.sym("x", function.size1_in(1)), ca.SX.sym("p", function.size1_in(3))
    derivative = function(0.0, x, ca.SX(0, 1), p, ca.SX(0, 1))[0]
    return ca.Function("reeled_jacobian", [x, p], [ca.jacobian(derivative, x)])
