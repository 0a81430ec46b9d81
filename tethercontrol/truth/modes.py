"""Linearisation of the bead model about its relative equilibrium, and its modes.

x = [r; v] in the rotating Earth-centred frame of :mod:`tethercontrol.truth.equilibrium`;
dx/dt = A dx with A = [[0, I], [da/dr, da/dv]] the exact (CasADi) Jacobian at rest, Coriolis and
damping included; with tension reels, that of the reeled chain (``truth.reel_linearisation``).
Eigenvalues are reported over the frame rate w (``frequency_ratio`` = omega / w).

Kinds (docs/conventions.md's vocabulary, plus ``orbit``): the three degrees of freedom of the centre
of mass (the orbit's in-plane and out-of-plane oscillations at about w, and the pair at zero of the
along-track drift and the family of equilibria) are the modes with the largest share of centre-of-mass
motion, M |dR_c|^2 / sum m |dr|^2. The others are classified as the assumed-mode model's are
(``tethercontrol.analysis.mode_kinds``): the displacement of tether j's nodes relative to body j, w(s) in the
tether frame (e1 along the equilibrium chord, e2 in the orbital plane, e3), as mean squares over s
(trapezoid rule on the nodes): libration = w2(1)^2 / 3 (the arc s c dtheta), in-plane transverse =
mean (w2 - s w2(1))^2, the same out of plane with w3, longitudinal = mean w1^2; on a tension reel
w1 is taken from the deployer, u(s), and its mean, what the reel has paid out, is the ``length``
share (mean u)^2, leaving the longitudinal mean (u - mean u)^2. Kinds are then assigned
(``kinds.assign``) so that each gets as many modes as it has degrees of freedom: N-1 in-plane and N-1
out-of-plane librations, K_j + 1 longitudinal (K_j on a tension reel, with one length) and K_j
transverse of each kind per tether.
"""

from __future__ import annotations

import numpy as np

from tethercontrol.analysis.modal import ModalResult, Mode
from tethercontrol.analysis.mode_kinds import VOCABULARY, assign, eigenmodes
from tethercontrol.truth.equilibrium import BeadEquilibrium, static_functions
from tethercontrol.truth.reel_linearisation import reeled_state_matrix

ORBIT = "orbit"


def bead_state_matrix(eq: BeadEquilibrium, damping: float = 0.0) -> np.ndarray:
    """A (6 nodes x 6 nodes) at the relative equilibrium; ``damping`` is c [s] (0: undamped)."""
    if eq.reeled is not None:
        return reeled_state_matrix(eq, damping)
    chain = eq.chain
    n = 3 * chain.n_nodes
    by_state = np.array(static_functions(chain.n_nodes)(eq.state, eq.parameters(damping))[1])
    return np.block([[np.zeros((n, n)), np.eye(n)], [by_state]])


def _tether_weights(eq: BeadEquilibrium, displacement: np.ndarray) -> dict[tuple[str, int], float]:
    """Mean-square displacements [m^2] by (kind, 1-based tether) of one mode's node displacements
    (nodes, 3), relative to the centre of mass (module docstring)."""
    chain, positions = eq.chain, eq.positions
    reels = {j: t.reel_alpha for j, t in enumerate(eq.reeled.tethers) if t.length_control == "tension"} if eq.reeled else {}
    weights = {}
    for j in range(chain.system.n_tethers):
        low, high = chain.body_nodes[j], chain.body_nodes[j + 1]
        e1 = positions[high] - positions[low]
        e1 /= np.linalg.norm(e1)
        e2 = np.cross([0.0, 0.0, 1.0], e1)
        e2 /= np.linalg.norm(e2)
        e3 = np.cross(e1, e2)
        w = (displacement[low : high + 1] - displacement[low]) @ np.column_stack([e1, e2, e3])
        s = chain.segment_s[j]
        along = w[:, 0] if reels.get(j, 1.0) == 1.0 else w[:, 0] - w[-1, 0]  # from the deployer
        paid = complex(np.trapezoid(along, s)) if j in reels else 0.0
        weights["length", j + 1] = abs(paid) ** 2
        weights["longitudinal", j + 1] = _mean_square(along - paid, s)
        weights["in-plane libration", j + 1] = float(np.abs(w[-1, 1]) ** 2 / 3.0)
        weights["in-plane transverse", j + 1] = _mean_square(w[:, 1] - s * w[-1, 1], s)
        weights["out-of-plane libration", j + 1] = float(np.abs(w[-1, 2]) ** 2 / 3.0)
        weights["out-of-plane transverse", j + 1] = _mean_square(w[:, 2] - s * w[-1, 2], s)
    return weights


def _mean_square(values: np.ndarray, s: np.ndarray) -> float:
    """The mean over s in [0, 1] of |values|^2, sampled at the nodes s (trapezoid rule)."""
    return float(np.trapezoid(np.abs(values) ** 2, s))


def bead_modes(eq: BeadEquilibrium, damping: float = 0.0) -> tuple[ModalResult, list[Mode]]:
    """The modes of the bead model at its relative equilibrium: (the tether modes as a
    ``ModalResult`` with the design model's kinds, eigenvalues over the frame rate; the centre of
    mass's ``orbit`` modes), module docstring. ``damping`` is c [s]."""
    chain = eq.chain
    nodes = chain.n_nodes
    listed = eigenmodes(bead_state_matrix(eq, damping), eq.rate)
    masses = chain.masses
    orbit_share, weights = [], []
    for k in range(len(listed.eigenvalues)):
        displacement = listed.right[: 3 * nodes, k].reshape(nodes, 3)
        centre = masses @ displacement / masses.sum()
        total = float(masses @ np.sum(np.abs(displacement) ** 2, axis=1))
        orbit_share.append(masses.sum() * float(np.sum(np.abs(centre) ** 2)) / total)
        weights.append(_tether_weights(eq, displacement - centre))
    # The centre of mass's three degrees of freedom: an oscillatory mode counts 1, a real one 1/2.
    orbit, count = [], 0.0
    for k in np.argsort(orbit_share)[::-1]:
        if count >= 3.0:
            break
        orbit.append(int(k))
        count += 0.5 if listed.real[k] else 1.0
    tether_modes = [k for k in range(len(listed.eigenvalues)) if k not in orbit]
    shares = []
    for k in tether_modes:
        total = sum(weights[k].values())
        shares.append({kind: sum(v for (kk, _), v in weights[k].items() if kk == kind) / total for kind in VOCABULARY})
    beads = sum(chain.beads)
    tethers = chain.system.n_tethers
    reels = 0 if eq.reeled is None else sum(t.length_control == "tension" for t in eq.reeled.tethers)
    dofs = {
        "in-plane libration": tethers,
        "out-of-plane libration": tethers,
        "length": reels,
        "longitudinal": beads + tethers - reels,
        "in-plane transverse": beads,
        "out-of-plane transverse": beads,
    }
    kinds = assign(shares, [bool(listed.real[k]) for k in tether_modes], dofs)
    rate = eq.rate
    table = []
    for index, (k, kind, share) in enumerate(zip(tether_modes, kinds, shares, strict=True), start=1):
        own = {j: v for (kk, j), v in weights[k].items() if kk == kind}
        table.append(Mode.of(index, listed.eigenvalues[k], rate, kind, max(own, key=own.get), listed.right[:, k], share))
    orbit_modes = [
        Mode.of(i, listed.eigenvalues[k], rate, ORBIT, 0, listed.right[:, k], {ORBIT: orbit_share[k]})
        for i, k in enumerate(orbit, start=1)
    ]
    return ModalResult(table, rate, ()), orbit_modes
