"""Reeled tethers on the bead model: a variable-length segment at the deployer, beads born from it
and absorbed into it (docs/truth-model.md, "Reeling").

A tether with ``length_control = "prescribed"`` (a law l(t)) or ``"tension"`` (an ideal, massless
reel on the input ``tension_j``) and its deployer at one end (alpha = 1: body j pays it out;
alpha = 0: body j + 1), or a law with another alpha reeled at both ends (:class:`SharedLaw`, each
end's part a reeled tether of its own up to the bead in the middle), keeps its beads as material
points of unstretched spacing L0 = l(0) / (K + 1).
The segment that joins the deployer to the nearest bead, the *reel segment*, has the rest length
lambda = l - A L0 (A beads out): l(t) of the law, so the tether's unstretched length is the law's;
on a tension input u the reel holds that segment's tension at u and has paid out
lambda = |d| / (1 + u / EA), d its chord. The nodes are masses as for a fixed tether (each segment's rho L half to each end), the
deployer's plus the material still on its reel, m_D0 - rho (l - l0) (Eq. 1). As lambda grows, mass
rho lambda' / 2 passes from the deployer's node to the first bead's; the mass that arrives carries
the velocity of the node it leaves, so the receiving node feels m' (v_source - v_receiver)
(deployment: the first bead, from the deployer; retrieval: the deployer, from the first bead) and
the chain's linear momentum changes by the external forces alone.

When lambda passes ``BIRTH`` L0 a bead is born on the reel segment, L0 (unstretched) from the first
bead, at the straight segment's point, moving as the paid-out material there does (the interpolated
velocity plus (1 - f) lambda' along the chord, f its place from the deployer; that momentum is taken
from the deployer); when it falls below ``ABSORPTION`` L0 the first bead is absorbed into the
deployer, its momentum shared between the deployer and the next node in the proportions its mass
goes to them. Both keep the chain's mass and momentum exactly; a birth on a straight segment keeps
its strain, an absorption loses the relative kinetic energy of the merged masses
(docs/truth-model.md). Lambda stays in [ABSORPTION L0, BIRTH L0].

The node count is fixed: the beads a run will ever need are in the state from the start; those not
yet paid out (or already reeled in) are *stowed*: they sit on their deployer, move with it, carry no
mass and join no active segment, so one compiled right-hand side serves the whole run.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.truth.actuator_law import LAW_PARAMETERS, law_expression
from tethercontrol.truth.crawlers import grip_rate, grip_split
from tethercontrol.truth.dynamics import ChainSymbols, ode_function, thrust_forces
from tethercontrol.truth.loads import load_forces

BIRTH = 2.0  # a bead is born when the reel segment is longer than this many L0 (it becomes BIRTH - 1)
ABSORPTION = 0.5  # the first bead is absorbed when it is shorter (it becomes ABSORPTION + 1)
CHECKS_PER_PIECE = 4  # configuration checks per L0 of length change: lambda moves at most L0 / 4 between


TENSION_REEL_GROWTH = 1.0  # a reel on a tension input may pay out this many times its initial length


@dataclass
class Reel:
    """One reeled tether's configuration: ``tether`` (0-based), ``lower`` (its deployer is body j,
    alpha = 1), ``deployer`` and ``far`` (node indices of its end bodies), ``nodes`` (its bead nodes
    from the deployer outwards), ``piece`` L0 [m], ``density`` rho [kg/m], ``stiffness`` EA [N],
    its law ``profile`` (None: a reel on the tension input ``tension_j``), ``stowed`` (how many of
    ``nodes`` are still on the reel), ``current``, its unstretched length l [m] now, and
    ``gripped``: one of a driven crawler's two reels (``truth.crawlers``: no input of its own)."""

    tether: int
    lower: bool
    deployer: int
    far: int
    nodes: tuple[int, ...]
    piece: float
    density: float
    stiffness: float
    initial_length: float
    profile: object
    stowed: int = 0
    segments: tuple[int, ...] = field(default=())  # its segments from the deployer outwards
    current: float = 0.0
    rate: float = 0.0  # l' [m/s] at the last update
    gripped: bool = False

    @functools.cached_property
    def law(self) -> ca.Function:
        """t [s] -> (l [m], l' [m/s]) of the length law, built once (a law's reel only)."""
        t = ca.SX.sym("t")
        length = self.profile.expression(t, self.initial_length)
        return ca.Function("reel_law", [t], [length, ca.jacobian(length, t)])

    @property
    def out(self) -> int:
        """Beads paid out."""
        return len(self.nodes) - self.stowed

    @property
    def reel_length(self) -> float:
        """lambda [m]: the length less the paid-out beads' pieces."""
        return self.current - self.out * self.piece

    def update(self, t: float, positions: np.ndarray, velocities: np.ndarray, tension: float) -> None:
        """``current`` and ``rate`` at ``t`` [s]: the law's, or for a tension reel its paid-out beads'
        pieces plus what holds the reel segment (chord d of the node ``positions``) at ``tension``,
        and its rate d.d' / (|d| (1 + u / EA)) (``velocities``; the held tension's own rate apart)."""
        if self.profile is not None:
            length, rate = self.law(t)
            self.current, self.rate = float(length), float(rate)
            return
        chord = positions[self.first] - positions[self.deployer]
        distance, stretched = float(np.linalg.norm(chord)), 1.0 + tension / self.stiffness
        self.current = self.out * self.piece + distance / stretched
        self.rate = float(chord @ (velocities[self.first] - velocities[self.deployer])) / (distance * stretched)

    @property
    def first(self) -> int:
        """The node at the reel segment's far end: the first bead out, or the far body."""
        return self.nodes[self.stowed] if self.out else self.far

    @property
    def reel_segment(self) -> int:
        return self.segments[self.stowed]


@dataclass(frozen=True)
class SharedLaw:
    """One end's share of a length law reeled at both ends (alpha other than 0 or 1, Eq. 1): the part
    of the tether on that end's side grows by ``share`` times the tether's, l_e(t) = l_e(0) + share
    (l(t) - l(0)), ``law`` the tether's law from its length ``length`` [m] (share alpha at body j,
    1 - alpha at body j + 1)."""

    law: object
    length: float
    share: float

    def expression(self, t, initial_length: float):
        """l_e(t) [m] (CasADi) from the end's part ``initial_length`` [m] at t = 0."""
        return initial_length + self.share * (self.law.expression(t, self.length) - self.length)


class ReelPlan(NamedTuple):
    """One reel of a tether: ``lower`` (at body j), ``extra`` (the beads it may need beyond its
    own), ``own`` (the tether's beads on its side at t = 0), ``length`` [m] (its part of the tether
    then: the whole with one reel) and ``profile`` (its law; None on a tension input)."""

    lower: bool
    extra: int
    own: int
    length: float
    profile: object


def reels_of(system: TetheredSystem, beads: tuple[int, ...]) -> dict[int, list[ReelPlan]]:
    """The reels of every reeled tether (0-based): one at its deployer (alpha 1: body j, 0: body
    j + 1), or for a law with another alpha one at each end, which share the tether's length change
    as alpha and 1 - alpha (:class:`SharedLaw`) and meet at a bead in its middle (``reeled_chain``).
    A reel's extra beads: for a law, up to its longest length; on a tension input,
    ``TENSION_REEL_GROWTH`` times its length. An InputError names the field the bead model cannot
    reel (alpha other than 0 or 1 on a tension input, a law that takes a reel's part below
    ABSORPTION + 1 pieces)."""
    found = {}
    gripped = {j: c for c in system.crawlers if c.driven for j in (c.below - 1, c.above - 1)}
    for j, (tether, k) in enumerate(zip(system.tethers, beads, strict=True)):
        if not tether.varies_in_length:
            continue
        where, alpha, piece = f"tethers[{j + 1}]", tether.reel_alpha, tether.length / (k + 1)
        if alpha not in (0.0, 1.0) and tether.profile is None:
            raise InputError(f"{where}.alpha", f"a tension reel pays out from one end on the beads (alpha 1 or 0, got {alpha:g})")
        if j in gripped:  # a driven crawler may take in the whole of its other tether
            crawler = gripped[j]
            other = system.tethers[crawler.above - 1 if j == crawler.below - 1 else crawler.below - 1]
            found[j] = [ReelPlan(alpha == 1.0, int(math.ceil(other.length / piece)) + 1, k, tether.length, None)]
            continue
        if tether.profile is None:
            found[j] = [ReelPlan(alpha == 1.0, int(math.ceil(TENSION_REEL_GROWTH * (k + 1))) + 1, k, tether.length, None)]
            continue
        if alpha in (0.0, 1.0):
            ends = [(alpha == 1.0, k, tether.length, 1.0, tether.profile)]
        else:  # a bead in the middle splits the tether: (k - 1) // 2 beads below it
            below = (k - 1) // 2
            ends = [
                (True, below, (below + 1) * piece, alpha, None),
                (False, k - 1 - below, (k - below) * piece, 1.0 - alpha, None),
            ]
        plans = []
        for lower, own, length, share, law in ends:
            law = law or SharedLaw(tether.profile, tether.length, share)
            shortest, longest = sorted(
                length + share * (value - tether.length) for value in tether.profile.length_range(tether.length)
            )
            if shortest < (ABSORPTION + 1.0) * piece:
                side = "" if len(ends) == 1 else f" (its part at body {j + 1 if lower else j + 2}, alpha = {alpha:g})"
                raise InputError(
                    f"{where}.profile",
                    f"reels in to {shortest:.6g} m{side}, below the {ABSORPTION + 1.0:g} pieces of {piece:.6g} m the bead model keeps out",
                )
            plans.append(ReelPlan(lower, int(math.ceil((longest - length) / piece)) + 1, own, length, law))
        found[j] = plans
    return found


def reel_parameters(reels: list[Reel], n_nodes: int, n_segments: int) -> np.ndarray:
    """The right-hand side's reel parameters at a configuration change (:func:`reel_function`): for
    every reel [its length reference (l for a law, lambda for a reel tension) at the change; mass
    coefficient (nodes); reel segment flag (segments); stowed flags (nodes); first-node flag
    (nodes)], then the active-segment flags."""
    active = np.ones(n_segments)
    parts = []
    for reel in reels:
        coefficient, segment, stowed, first = np.zeros(n_nodes), np.zeros(n_segments), np.zeros(n_nodes), np.zeros(n_nodes)
        coefficient[reel.deployer], coefficient[reel.first] = -1.0, 1.0
        segment[reel.reel_segment] = 1.0
        stowed[list(reel.nodes[: reel.stowed])] = 1.0
        first[reel.first] = 1.0
        active[list(reel.segments[: reel.stowed])] = 0.0
        reference = reel.current if reel.profile is not None else reel.reel_length
        parts += [[reference], coefficient, segment, stowed, first]
    return np.concatenate(parts + [active])


def reel_block(n_nodes: int) -> int:
    """Parameters per reel in :func:`reel_parameters`."""
    return 1 + 3 * n_nodes + n_nodes - 1


class _ReelPart(NamedTuple):
    """One reel's share of ``reel_function``'s symbols: its length reference and flags (as
    ``reel_parameters`` lays them out), and its reel segment's chord length [m] and that length's
    rate [m/s]."""

    reference: ca.SX
    coefficient: ca.SX
    segment: ca.SX
    stowed: ca.SX
    first: ca.SX
    distance: ca.SX
    distance_rate: ca.SX


@functools.cache
def reel_function(
    n_nodes: int,
    body_nodes: tuple[int, ...],
    reels: tuple[tuple, ...],
    lagged: bool = False,
    air_points: int = 0,
    load=None,
    owners: tuple[int, ...] = (),
    grips: tuple[tuple[int, int], ...] = (),
) -> ca.Function:
    """``ode(t, x, z, p, u)`` of a chain with reeled tethers ``reels`` = ((deployer node, profile or
    None, initial length [m], rho [kg/m], EA [N]), ...): p is ``dynamics``' [mu, c, w, o, masses,
    EA, L0] at the last configuration change, then :func:`reel_parameters`, the orbital-frame
    thrust of every body (3 each, ``thrust.thrust_names`` order) and the input tension [N] of every
    reel without a law (in the reels' order); ``lagged``: each of those inputs is instead a function
    of time through its actuator's law (``actuator_law``, LAW_PARAMETERS numbers each, same order).
    ``air_points`` > 0: with J2 and drag (``dynamics``; their parameters after L0), a segment on the
    reel meeting no air; ``load``: a distributed load (``loads``) on the segments out of the reels,
    ``owners`` every segment's tether (1-based); ``grips``: the driven crawlers' pairs of reels
    (indices in ``reels``, below then above), whose inputs (the drive [N], one per pair) follow the
    reel tensions and which hold no tension input of their own.

    A reel with a law (``profile``): between changes the deployer's mass follows
    -rho (l(t) - l_a) / 2, the first node's +rho (l(t) - l_a) / 2 and the reel segment's rest length
    l(t) - l_a. A reel on a tension input u holds its segment's tension at u (an ideal, massless
    reel): it has paid out lambda = |d| / (1 + u / EA), d the segment's chord, and the masses follow
    lambda - lambda_a alike; a grip splits its material by :func:`crawlers.grip_split` and holds
    its two segments at T_b and T_b + F. Either way the mass in transit carries its source's velocity (module
    docstring) and a stowed node moves with its deployer."""
    sym = ChainSymbols(n_nodes, air_points)
    s, block = n_nodes - 1, reel_block(n_nodes)
    gripped = {index for pair in grips for index in pair}
    tensioned = sum(profile is None and k not in gripped for k, (_, profile, *_) in enumerate(reels))
    width = LAW_PARAMETERS if lagged else 1
    extra = ca.SX.sym("reels", len(reels) * block + s + width * (3 * len(body_nodes) + tensioned + len(grips)))
    given = extra[len(reels) * block + s :]
    applied = law_expression(sym.t, given) if lagged else given  # the inputs at t
    thrust, inputs = applied[: 3 * len(body_nodes)], applied[3 * len(body_nodes) :]
    masses, rest, flux = sym.masses, sym.rest, ca.SX.zeros(3, n_nodes)
    rest_rate = ca.SX.zeros(1, s)  # the rest lengths' rates (a law's reel segment)
    parts = []
    for k, (deployer, *_) in enumerate(reels):
        offset = k * block
        coefficient, segment, stowed, first = (
            extra[offset + 1 + a : offset + 1 + b].T
            for a, b in ((0, n_nodes), (n_nodes, n_nodes + s), (n_nodes + s, 2 * n_nodes + s), (2 * n_nodes + s, 3 * n_nodes + s))
        )
        r_first, v_first = ca.mtimes(sym.r, first.T), ca.mtimes(sym.v, first.T)  # 3 x 1
        chord = r_first - sym.r[:, deployer]
        distance = ca.norm_2(chord)
        rate = ca.dot(chord, v_first - sym.v[:, deployer]) / distance
        parts.append(_ReelPart(extra[offset], coefficient, segment, stowed, first, distance, rate))
    changes, held, used = [None] * len(reels), [], 0  # (lambda - its reference, lambda') per reel
    for k, (_, profile, initial_length, _, stiffness) in enumerate(reels):
        reference, segment, distance, distance_rate = (
            parts[k].reference,
            parts[k].segment,
            parts[k].distance,
            parts[k].distance_rate,
        )
        if profile is not None:
            law = profile.expression(sym.t, initial_length)
            changes[k] = (law - reference, ca.jacobian(law, sym.t))
            rest = rest + segment * changes[k][0]
            rest_rate = rest_rate + segment * changes[k][1]
        elif k not in gripped:
            u = inputs[used]
            used += 1
            stretched = 1.0 + u / stiffness
            # lambda = |d| / (1 + u / EA); lambda' = d.d' / (|d| (1 + u / EA)) - |d| u' / (EA (1 + u / EA)^2),
            # u' from a lagged input's law
            rate = distance_rate / stretched - distance * ca.jacobian(u, sym.t) / (stiffness * stretched**2)
            changes[k] = (distance / stretched - reference, rate)
            held.append((segment, ca.fmax(u, 0.0)))
    for g, (b, a) in enumerate(grips):  # a driven crawler's grip: truth.crawlers
        below, above, drive, stiffness = parts[b], parts[a], inputs[tensioned + g], reels[b][4]
        total = below.reference + above.reference
        split = grip_split(below.distance, above.distance, total, drive / stiffness)
        rate = grip_rate(below.distance, above.distance, total, split, below.distance_rate, above.distance_rate,
                         ca.jacobian(drive, sym.t) / stiffness)  # fmt: skip
        changes[b], changes[a] = (split - below.reference, rate), (total - split - above.reference, -rate)
        pull = stiffness * (below.distance / split - 1.0)
        held += [(below.segment, ca.fmax(pull, 0.0)), (above.segment, ca.fmax(pull + drive, 0.0))]
    moving = sym.inertial_velocity()  # the mass in transit carries its source's (in a turning frame too)
    stowed_of = []
    for k, (deployer, _, _, density, _) in enumerate(reels):
        coefficient, stowed, first = parts[k].coefficient, parts[k].stowed, parts[k].first
        change, rate = changes[k]
        masses = masses + coefficient * density * change / 2.0
        transit = density * rate / 2.0  # kg/s from the deployer to the first node (negative: back)
        jump = moving[:, deployer] - ca.mtimes(moving, first.T)  # source minus receiver, paying out
        flux = flux + ca.mtimes(ca.fmax(transit, 0.0) * jump, first)
        flux[:, deployer] -= ca.fmax(-transit, 0.0) * jump
        stowed_of.append((deployer, stowed))
    active = extra[len(reels) * block : len(reels) * block + s].T
    # the chain's segments with the varying rest lengths; a segment on the reel carries nothing
    length = ca.sqrt(ca.sum1(sym.d * sym.d) + (1.0 - active))
    d_dot = sym.v[:, 1:] - sym.v[:, :-1]
    strain = length / rest - 1.0
    # e' = d.d' / (|d| L) - |d| L' / L^2: paying out is not stretching
    strain_rate = ca.sum1(sym.d * d_dot) / (length * rest) - length * rest_rate / rest**2
    pull = sym.stiffness * (strain + sym.c * strain_rate)
    tension = active * ca.if_else(ca.logic_and(strain > 0.0, pull > 0.0), pull, 0.0)
    free = active  # the segments whose slack the integrators watch: out of the reel, not held
    for segment, u in held:  # a reel on a tension input holds its segment at it
        tension = tension * (1.0 - segment) + segment * u
        free = free * (1.0 - segment)
    sym.length, sym.strain, sym.tension = length, strain, tension
    sym.watched = free * ca.fmin(strain, strain + sym.c * strain_rate) + (1.0 - free)
    if sym.perturbed:
        sym.segment_drag = sym.segment_drag * active
    flux = flux + thrust_forces(sym, body_nodes, thrust, masses)
    if load is not None:  # on the segments out of the reel
        flux = flux + load_forces(sym, load, np.array(owners), active)
    force = sym.forces(flux)
    # a stowed node is part of its deployer: the deployer feels every force on it (the reel segment's pull, drag, load)
    for deployer, stowed in stowed_of:
        force[:, deployer] += ca.mtimes(force, stowed.T)
    sym.masses = masses + sum(stowed for _, stowed in stowed_of)  # a stowed node's own equation is replaced
    acceleration = sym.acceleration_from(force)
    for deployer, stowed in stowed_of:
        follows = ca.repmat(stowed, 3, 1)
        acceleration = (1.0 - follows) * acceleration + follows * ca.repmat(acceleration[:, deployer], 1, n_nodes)
    return ode_function("tc_beads_reeled", sym, acceleration, extra=extra)


def has_reels(system: TetheredSystem) -> bool:
    """Some tether of ``system`` is reeled (a length law or a reel tension input): its bead model is
    this module's chain (``reeled_run``)."""
    return any(tether.varies_in_length for tether in system.tethers)
