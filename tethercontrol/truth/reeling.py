"""Reeled tethers on the bead model: a variable-length segment at the deployer, beads born from it
and absorbed into it (docs/truth-model.md, "Reeling").

A tether with ``length_control = "prescribed"`` and its deployer at one end (alpha = 1: body j pays
it out; alpha = 0: body j + 1) keeps its beads as material points of unstretched spacing
L0 = l(0) / (K + 1). The segment that joins the deployer to the nearest bead, the *reel segment*,
has the rest length lambda = l(t) - A L0 (A beads out), so the tether's unstretched length is the
law's. The nodes are masses as for a fixed tether (each segment's rho L half to each end), the
deployer's plus the material still on its reel, m_D0 - rho (l - l0) (Eq. 1). As lambda grows, mass
rho lambda' / 2 passes from the deployer's node to the first bead's; the mass that arrives carries
the velocity of the node it leaves, so the receiving node feels m' (v_source - v_receiver)
(deployment: the first bead, from the deployer; retrieval: the deployer, from the first bead) and
the chain's linear momentum changes by the external forces alone.

When lambda passes ``BIRTH`` L0 a bead is born on the reel segment, L0 (unstretched) from the first
bead, at the straight segment's point and velocity there; when it falls below ``ABSORPTION`` L0 the
first bead is absorbed into the deployer, its momentum shared between the deployer and the next node
in the proportions its mass goes to them. Both keep the chain's mass and momentum exactly; a birth on
a straight segment keeps its strain, an absorption loses the relative kinetic energy of the merged
masses (docs/truth-model.md). Lambda stays in [ABSORPTION L0, BIRTH L0].

The node count is fixed: the beads a run will ever need are in the state from the start; those not
yet paid out (or already reeled in) are *stowed*: they sit on their deployer, move with it, carry no
mass and join no active segment, so one compiled right-hand side serves the whole run.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.truth.dynamics import ChainSymbols, ode_function

BIRTH = 2.0  # a bead is born when the reel segment is longer than this many L0 (it becomes BIRTH - 1)
ABSORPTION = 0.5  # the first bead is absorbed when it is shorter (it becomes ABSORPTION + 1)
CHECKS_PER_PIECE = 4  # configuration checks per L0 of length change: lambda moves at most L0 / 4 between


@dataclass
class Reel:
    """One reeled tether's configuration: ``tether`` (0-based), ``lower`` (its deployer is body j,
    alpha = 1), ``deployer`` and ``far`` (node indices of its end bodies), ``nodes`` (its bead nodes
    from the deployer outwards), ``piece`` L0 [m], ``density`` rho [kg/m], ``stowed`` (how many of
    ``nodes`` are still on the reel) and the law ``length(t)`` [m]."""

    tether: int
    lower: bool
    deployer: int
    far: int
    nodes: tuple[int, ...]
    piece: float
    density: float
    initial_length: float
    profile: object
    stowed: int = 0
    segments: tuple[int, ...] = field(default=())  # its segments from the deployer outwards

    @property
    def out(self) -> int:
        """Beads paid out."""
        return len(self.nodes) - self.stowed

    def length(self, t: float) -> float:
        return float(self.profile.evaluate(t, self.initial_length)[0][0])

    def reel_length(self, t: float) -> float:
        """lambda [m]: the law's length less the paid-out beads' pieces."""
        return self.length(t) - self.out * self.piece

    @property
    def first(self) -> int:
        """The node at the reel segment's far end: the first bead out, or the far body."""
        return self.nodes[self.stowed] if self.out else self.far

    @property
    def reel_segment(self) -> int:
        return self.segments[self.stowed]


def reels_of(system: TetheredSystem, beads: tuple[int, ...]) -> dict[int, tuple[bool, int]]:
    """For every reeled tether (0-based): (lower deployer, the beads it will need beyond its K), or
    an InputError naming the field the bead model cannot reel (a tension-controlled length, an alpha
    other than 0 or 1, a law that goes below one piece)."""
    found = {}
    for j, (tether, k) in enumerate(zip(system.tethers, beads, strict=True)):
        if tether.length_control == "fixed":
            continue
        where = f"tethers[{j + 1}]"
        if tether.length_control != "prescribed":
            raise InputError(
                f"{where}.length_control", "the bead model reels prescribed lengths only (a reel tension input is later work)"
            )
        if tether.reel_alpha not in (0.0, 1.0):
            raise InputError(f"{where}.alpha", f"the bead model reels from one end (alpha 1 or 0, got {tether.reel_alpha})")
        piece = tether.length / (k + 1)
        shortest, longest = tether.profile.length_range(tether.length)
        if shortest < (ABSORPTION + 1.0) * piece:
            raise InputError(
                f"{where}.profile",
                f"reels in to {shortest:.6g} m, below the {ABSORPTION + 1.0:g} pieces of {piece:.6g} m the bead model keeps out",
            )
        found[j] = (tether.reel_alpha == 1.0, int(math.ceil((longest - tether.length) / piece)) + 1)
    return found


def reel_parameters(reels: list[Reel], n_nodes: int, n_segments: int, t: float) -> np.ndarray:
    """The right-hand side's reel parameters at a configuration change at ``t`` [s] (:func:`reel_function`):
    for every reel [l(t); mass coefficient (nodes); reel segment flag (segments); stowed flags
    (nodes); first-node flag (nodes)], then the active-segment flags."""
    active = np.ones(n_segments)
    parts = []
    for reel in reels:
        coefficient, segment, stowed, first = np.zeros(n_nodes), np.zeros(n_segments), np.zeros(n_nodes), np.zeros(n_nodes)
        coefficient[reel.deployer], coefficient[reel.first] = -1.0, 1.0
        segment[reel.reel_segment] = 1.0
        stowed[list(reel.nodes[: reel.stowed])] = 1.0
        first[reel.first] = 1.0
        active[list(reel.segments[: reel.stowed])] = 0.0
        parts += [[reel.length(t)], coefficient, segment, stowed, first]
    return np.concatenate(parts + [active])


@functools.cache
def reel_function(n_nodes: int, reels: tuple[tuple[int, object, float, float], ...]) -> ca.Function:
    """``ode(t, x, z, p, u)`` of a chain with reeled tethers ``reels`` = ((deployer node, profile,
    initial length [m], rho [kg/m]), ...): p is ``dynamics``' [mu, c, w, o, masses, EA, L0] at the
    last configuration change, then :func:`reel_parameters`. Between changes the deployer's mass
    follows -rho (l(t) - l_a) / 2, the first node's +rho (l(t) - l_a) / 2 and the reel segment's
    rest length l(t) - l_a from their values at the change (l_a), the mass in transit carries its
    source's velocity (module docstring), and a stowed node moves with its deployer."""
    sym = ChainSymbols(n_nodes)
    s = n_nodes - 1
    extra = ca.SX.sym("reels", len(reels) * (1 + 3 * n_nodes + s) + s)
    masses, rest, flux = sym.masses, sym.rest, ca.SX.zeros(3, n_nodes)
    stowed_of, offset = [], 0
    for deployer, profile, initial_length, density in reels:
        l_a = extra[offset]
        coefficient = extra[offset + 1 : offset + 1 + n_nodes].T
        segment = extra[offset + 1 + n_nodes : offset + 1 + n_nodes + s].T
        stowed = extra[offset + 1 + n_nodes + s : offset + 1 + 2 * n_nodes + s].T
        first = extra[offset + 1 + 2 * n_nodes + s : offset + 1 + 3 * n_nodes + s].T
        offset += 1 + 3 * n_nodes + s
        length = profile.expression(sym.t, initial_length)
        rate = ca.jacobian(length, sym.t)
        masses = masses + coefficient * density * (length - l_a) / 2.0
        rest = rest + segment * (length - l_a)
        v_first = ca.mtimes(sym.v, first.T)  # 3 x 1
        transit = density * rate / 2.0  # kg/s from the deployer to the first node (negative: back)
        towards_first = ca.fmax(transit, 0.0) * (sym.v[:, deployer] - v_first)
        towards_deployer = ca.fmax(-transit, 0.0) * (v_first - sym.v[:, deployer])
        flux = flux + ca.mtimes(towards_first, first)
        flux[:, deployer] += towards_deployer
        stowed_of.append((deployer, stowed))
    active = extra[offset:].T
    # the chain's segments with the varying rest lengths; a segment on the reel carries nothing
    length = ca.sqrt(ca.sum1(sym.d * sym.d) + (1.0 - active))
    d_dot = sym.v[:, 1:] - sym.v[:, :-1]
    strain = length / rest - 1.0
    pull = sym.stiffness * (strain + sym.c * ca.sum1(sym.d * d_dot) / (length * rest))
    sym.length, sym.strain = length, strain
    sym.tension = active * ca.if_else(ca.logic_and(strain > 0.0, pull > 0.0), pull, 0.0)
    # a stowed node is part of its deployer: the deployer feels the pull on it (the reel segment's)
    pull = ca.repmat(sym.tension / length, 3, 1) * sym.d
    zero = ca.SX.zeros(3, 1)
    spring = ca.horzcat(pull, zero) - ca.horzcat(zero, pull)
    for deployer, stowed in stowed_of:
        flux[:, deployer] += ca.mtimes(spring, stowed.T)
    sym.masses = masses + sum(stowed for _, stowed in stowed_of)  # a stowed node's own equation is replaced
    acceleration = sym.acceleration(flux)
    for deployer, stowed in stowed_of:
        follows = ca.repmat(stowed, 3, 1)
        acceleration = (1.0 - follows) * acceleration + follows * ca.repmat(acceleration[:, deployer], 1, n_nodes)
    return ode_function("tc_beads_reeled", sym, acceleration, extra=extra)
