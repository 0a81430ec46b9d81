"""A chain with reeled tethers (``reeling.py``): its nodes (stowed beads included), segments and
reels, its configuration (node masses and rest lengths at the reels' current lengths) and what
bounds its axial rate. Integrated by ``reeled_run``.
"""

from __future__ import annotations

import numpy as np

from tethercontrol.system.definition import TetheredSystem
from tethercontrol.truth.chain import BeadChain, body_masses
from tethercontrol.truth.crawlers import update_grip
from tethercontrol.truth.reeling import ABSORPTION, Reel, reels_of


class ReeledChain:
    """A chain with stowed beads for its reels (``reeling.py``), nodes numbered as ``truth.chain``'s:
    ``reels`` (:class:`Reel`, one per reeled tether, two where a law reels at both ends), ``counts``
    (bead nodes per tether, stowed ones included), ``owner`` (each segment's tether, 0-based),
    ``stiffness`` (each segment's EA [N]), ``body_nodes``, ``masses`` and ``rest`` (at t = 0,
    :meth:`configuration`), and how it is integrated: ``damping`` c [s], ``integration``
    (``result.integration_options``) and ``load``."""

    def __init__(self, system: TetheredSystem, beads: tuple[int, ...]):
        plan = reels_of(system, beads)
        gripped = {j for c in system.crawlers if c.driven for j in (c.below - 1, c.above - 1)}
        masses, stiffness, owner, body_nodes, self.reels = [0.0], [], [], [0], []
        for j, (tether, k) in enumerate(zip(system.tethers, beads, strict=True)):
            ends = plan.get(j, [])
            count = k + sum(end.extra for end in ends)
            first_node = len(masses)
            masses += [0.0] * count + [0.0]
            stiffness += [tether.axial_stiffness] * (count + 1)
            owner += [j] * (count + 1)
            body_nodes.append(len(masses) - 1)
            nodes, segments = tuple(range(first_node, first_node + count)), tuple(range(len(owner) - count - 1, len(owner)))
            # one reel: every node and segment of the tether; two: those on either side of the bead
            # that joins them (after the lower reel's stowed and own beads)
            split = ends[0].extra + ends[0].own if len(ends) == 2 else count
            sides = [(nodes[:split], segments[: split + 1]), (nodes[split + 1 :], segments[split + 1 :])]
            for end, (own_nodes, own_segments) in zip(ends, sides[: len(ends)], strict=True):
                far = nodes[split] if len(ends) == 2 else body_nodes[j + 1 if end.lower else j]
                deployer = body_nodes[j] if end.lower else body_nodes[j + 1]
                order = 1 if end.lower else -1
                reel = Reel(j, end.lower, deployer, far, own_nodes[::order], tether.length / (k + 1), tether.density,
                            tether.axial_stiffness, end.length, end.profile, end.extra, own_segments[::order], end.length,
                            gripped=j in gripped)  # fmt: skip
                self.reels.append(reel)
        by_tether = {reel.tether: reel for reel in self.reels}
        self.grips = [(by_tether[c.below - 1], by_tether[c.above - 1]) for c in system.crawlers if c.driven]
        self.system, self.beads = system, beads
        self.counts = tuple(k + sum(end.extra for end in plan.get(j, [])) for j, k in enumerate(beads))
        self.stiffness, self.owner = np.array(stiffness, float), np.array(owner, int)
        self.body_nodes = np.array(body_nodes, int)
        self.n_nodes, self.n_segments = len(masses), len(owner)
        self.masses, self.rest = self.configuration()
        # how it is integrated (``prepared_reels`` sets them from the run's arguments)
        self.damping, self.integration, self.load = 0.0, {"method": "verlet"}, None

    def of_tether(self, j: int) -> list[Reel]:
        """Tether j's (0-based) reels: none, one, or one at each end (lower first)."""
        return [reel for reel in self.reels if reel.tether == j]

    @property
    def tension_reels(self) -> list[Reel]:
        """The reels on a tension input (no law, no grip), in the tethers' order."""
        return [reel for reel in self.reels if reel.profile is None and not reel.gripped]

    @property
    def grip_indices(self) -> tuple[tuple[int, int], ...]:
        """The driven crawlers' reels (below, above) as indices in :attr:`reels`."""
        return tuple((self.reels.index(below), self.reels.index(above)) for below, above in self.grips)

    def update(self, t: float, x: np.ndarray, inputs: np.ndarray) -> None:
        """Every reel's current length at ``t`` [s] for the state x under the reels' ``inputs`` [N]:
        the tensions of the :attr:`tension_reels`, then the drives of the :attr:`grips`
        (``crawlers.update_grip``)."""
        n = self.n_nodes
        positions, velocities = x[: 3 * n].reshape(n, 3), x[3 * n :].reshape(n, 3)
        tensioned = len(self.tension_reels)
        held = dict(zip((id(reel) for reel in self.tension_reels), inputs[:tensioned], strict=True))
        for reel in self.reels:
            if not reel.gripped:
                reel.update(t, positions, velocities, held.get(id(reel), 0.0))
        for (below, above), drive in zip(self.grips, inputs[tensioned:], strict=True):
            update_grip(below, above, positions, velocities, float(drive))

    def configuration(self) -> tuple[np.ndarray, np.ndarray]:
        """(node masses [kg], 0 where stowed; rest lengths [m], 1 where on a reel) at the reels'
        current lengths: each active segment's rho L half to each end, the bodies' own masses less
        the material their reels have paid out (Eq. 1)."""
        system = self.system
        masses = np.zeros(self.n_nodes)
        masses[self.body_nodes] = body_masses(system)
        rest = np.ones(self.n_segments)
        for j, tether in enumerate(system.tethers):
            rest[self.owner == j] = tether.length / (self.beads[j] + 1)
        spread = self.active_segments()  # shared by the segment's two neighbours in the chain
        for reel in self.reels:
            reel_length = reel.reel_length
            masses[reel.deployer] -= reel.density * (reel.current - reel.initial_length)
            rest[reel.reel_segment] = reel_length
            spread[reel.reel_segment] = False  # it joins the deployer (its stowed beads are on it) to the first bead
            masses[[reel.deployer, reel.first]] += 0.5 * reel.density * reel_length
        density = np.array([system.tethers[j].density for j in self.owner])
        half = np.where(spread, 0.5 * density * rest, 0.0)
        masses[:-1] += half
        masses[1:] += half
        return masses, rest

    def active_segments(self) -> np.ndarray:
        """Which segments carry tension now (those on a reel do not), (segments,) bool."""
        active = np.ones(self.n_segments, bool)
        for reel in self.reels:
            active[list(reel.segments[: reel.stowed])] = False
        return active

    def highest_rate(self) -> float:
        """An upper bound of the axial rate [rad/s] over the run: 2 sqrt(k / m) with the stiffest
        reel segment (ABSORPTION L0) and the lightest node next to it, ((1 + ABSORPTION) / 2) rho L0."""
        rates = []
        for j, tether in enumerate(self.system.tethers):
            piece = tether.length / (self.beads[j] + 1)
            reeled = any(r.tether == j for r in self.reels)
            k = tether.axial_stiffness / (ABSORPTION * piece if reeled else piece)
            m = tether.density * piece * ((1.0 + ABSORPTION) / 2.0 if reeled else 1.0)
            rates.append(2.0 * np.sqrt(k / min(m, *[b.mass for b in self.system.bodies])))
        return float(max(rates))

    def current_chain(self) -> BeadChain:
        """The configuration now (:meth:`configuration`, at the reels' current lengths) as a BeadChain."""
        masses, rest = self.configuration()
        return BeadChain(self.system, self.counts, masses, rest, self.stiffness, self.owner, self.body_nodes)

    def as_chain(self) -> BeadChain:
        """The configuration at t = 0 as a BeadChain (for the result)."""
        return BeadChain(self.system, self.counts, self.masses, self.rest, self.stiffness, self.owner, self.body_nodes)
