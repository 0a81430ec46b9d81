"""The lumped-mass ("bead") discretisation of a system: node masses and axial segments.

Every tether j of unstretched length l_j is cut into K_j + 1 equal segments of unstretched length
L0_j = l_j / (K_j + 1), joined by K_j beads. The nodes form one chain, numbered from the lowest:
body 1, the K_1 beads of tether 1 (upwards), body 2, ..., body N; segment m joins nodes m and m + 1.
Each segment's tether mass rho_j L0_j is split half to each end node, so an interior bead weighs
rho_j L0_j and body i weighs m_i + (rho_{i-1} L0_{i-1} + rho_i L0_i) / 2: the chain's total mass is
the system's, and its first moment is that of the continuous tether for any configuration linear in
the unstretched coordinate (the trapezoid rule).

Fixed-length tethers and no crawlers; reeled tethers (and crawlers) are ``truth.reeling``'s chain.
A body held at the centre of mass (infinite mass) weighs ``HELD`` times the rest of the system
(:func:`body_masses`): the tethers move it by 1e-20 of what they move the rest, below round-off.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.system.definition import TetheredSystem


@dataclass(frozen=True)
class BeadChain:
    """The nodes and segments of a system's bead model (module docstring).

    Attributes
    ----------
    system : TetheredSystem
        The system discretised.
    beads : tuple of int
        Beads K_j of every tether.
    masses : numpy.ndarray
        Node masses [kg], (nodes,).
    rest_lengths : numpy.ndarray
        Unstretched segment lengths L0 [m], (segments,).
    stiffness : numpy.ndarray
        EA of the tether each segment belongs to [N], (segments,).
    tether_of_segment : numpy.ndarray
        0-based tether of every segment.
    body_nodes : numpy.ndarray
        Node index of every body, (N,).
    """

    system: TetheredSystem
    beads: tuple[int, ...]
    masses: np.ndarray
    rest_lengths: np.ndarray
    stiffness: np.ndarray
    tether_of_segment: np.ndarray
    body_nodes: np.ndarray

    @property
    def n_nodes(self) -> int:
        return len(self.masses)

    @property
    def n_segments(self) -> int:
        return len(self.rest_lengths)

    @property
    def segment_s(self) -> list[np.ndarray]:
        """For every tether, the unstretched coordinate s = x / l of its K_j + 2 nodes (0 at body j)."""
        return [np.linspace(0.0, 1.0, k + 2) for k in self.beads]

    @property
    def air_points(self) -> int:
        """0 when the system declares no perturbation, else the points of its density table (2 for
        an exponential atmosphere or none): its runs use the perturbed equations."""
        air = self.system.perturbations.atmosphere
        if not self.system.perturbations.any:
            return 0
        return 2 if air is None else len(air.log_table()[0])

    def parameters(self, damping: float = 0.0, rate: float = 0.0, origin=(0.0, 0.0, 0.0), perturbed: bool = False) -> np.ndarray:
        """The parameter vector of ``dynamics.chain_functions``: [mu, c [s], frame rate w [rad/s],
        origin o [m], node masses, segment EA, segment L0], and with ``perturbed`` the perturbation
        parameters (:meth:`perturbation_parameters`)."""
        head = [self.system.orbit.mu, damping, rate, *origin]
        vector = np.concatenate([head, self.masses, self.stiffness, self.rest_lengths])
        return np.concatenate([vector, self.perturbation_parameters()]) if perturbed else vector

    def perturbation_parameters(self) -> np.ndarray:
        """[C_J2 = mu J2 R^2, the pole (3, perifocal), the air's rate [rad/s], the density table's
        radii [m] and ln densities, node drag factors C_D A / 2 [m^2], segment drag factors C_D d / 2
        [m]] (``dynamics``); no atmosphere is a table of ln rho = -1000 (rho = 0 in doubles)."""
        system = self.system
        orbit, perturbations = system.orbit, system.perturbations
        air = perturbations.atmosphere
        if air is None:
            density = [0.0, orbit.surface, orbit.surface + 1.0, -1000.0, -1000.0]
        else:
            heights, logs = air.log_table()
            density = [air.air_rate, *(orbit.surface + heights), *logs]
        nodes = np.zeros(self.n_nodes)
        nodes[self.body_nodes] = [body.drag_factor for body in system.bodies]
        segments = np.array([system.tethers[j].drag_factor for j in self.tether_of_segment])
        head = [orbit.mu * perturbations.j2 * orbit.surface**2, *orbit.pole, *density]
        return np.concatenate([head, nodes, segments])

    def tether_segments(self, j: int) -> np.ndarray:
        """0-based segment indices of tether j (0-based), from body j up."""
        return np.flatnonzero(self.tether_of_segment == j)

    def highest_axial_rate(self) -> float:
        """The chain's highest axial angular frequency [rad/s], estimated as 2 sqrt(k / m) with
        k = EA / L0 of a segment and m the lighter of its end nodes, the largest over the segments:
        the top of the spectrum of a uniform chain of beads (2 sqrt(k/m) sin(pi K / (2 (K + 1)))),
        which the interior beads of every tether are."""
        k = self.stiffness / self.rest_lengths
        lightest = np.minimum(self.masses[:-1], self.masses[1:])
        return float(2.0 * np.sqrt(np.max(k / lightest)))


def beads_per_tether(system: TetheredSystem, beads: int | Sequence[int]) -> tuple[int, ...]:
    counts = [beads] * system.n_tethers if isinstance(beads, (int, np.integer)) and not isinstance(beads, bool) else beads
    try:
        counts = list(counts)  # type: ignore[arg-type]
    except TypeError:
        raise InputError("beads", f"must be an integer >= 1 or one per tether (got {beads!r})") from None
    if len(counts) != system.n_tethers:
        raise InputError("beads", f"needs one count per tether ({system.n_tethers}), got {len(counts)}")
    for j, k in enumerate(counts, start=1):
        where = "beads" if isinstance(beads, (int, np.integer)) else f"beads[{j}]"
        if not isinstance(k, (int, np.integer)) or isinstance(k, bool):
            raise InputError(where, f"must be an integer (got {k!r})")
        if k < 1:
            raise InputError(where, f"must be >= 1 bead per tether (got {k})")
    return tuple(int(k) for k in counts)


def supported(system: TetheredSystem, reeling: bool = False) -> None:
    """Raise an InputError naming the field of anything the bead model does not (yet) model:
    a tether that is not of fixed length or a crawler (unless ``reeling``: ``truth.reeling`` checks
    its own, ``truth.crawlers`` the crawlers), a massless tether. A body of infinite mass (held at
    the centre of mass) is a node of :func:`body_masses`'s mass."""
    for j, tether in enumerate(system.tethers, start=1):
        if tether.density <= 0.0:
            raise InputError(
                f"tethers[{j}].density", "a massless tether has no beads to carry (the bead model needs density > 0)"
            )
        if tether.varies_in_length and not reeling:
            raise InputError(
                f"tethers[{j}].length_control",
                f"a chain of fixed segments takes fixed-length tethers (got {tether.length_control!r}); a reeled one runs in "
                "simulate_beads, and one on a tension reel has its equilibrium and modes in bead_equilibrium and bead_modes",
            )
    if system.crawlers and not reeling:
        raise InputError(
            "crawlers[1].body",
            f"the bead model's equilibrium, modes and cross-check take no crawlers (crawler on body {system.crawlers[0].body}); "
            "a crawler runs in simulate_beads",
        )


HELD = 1e20  # a held body's node mass over the rest of the system's: its acceleration by the tethers is below round-off


def body_masses(system: TetheredSystem) -> np.ndarray:
    """The bodies' node masses [kg]: their own, a held body's (infinite mass, at the centre of mass)
    ``HELD`` times the rest of the system's (bodies and tethers), so that the tethers move it by
    1e-20 of what they move the others (below every state's round-off) and the centre of mass of
    the nodes is its node."""
    masses = np.array([b.mass for b in system.bodies], float)
    held = ~np.isfinite(masses)
    if held.any():
        masses[held] = HELD * (masses[~held].sum() + sum(t.density * t.length for t in system.tethers))
    return masses


def bead_chain(system: TetheredSystem, beads: int | Sequence[int]) -> BeadChain:
    """The bead chain of ``system`` with ``beads`` beads per tether (an int, or one per tether).

    Raises
    ------
    InputError
        ``beads`` (or ``beads[j]``) is not an integer >= 1; the system has what the model lacks
        (:func:`supported`).
    """
    supported(system)
    counts = beads_per_tether(system, beads)
    masses = [body_masses(system)[0]]
    rest, stiffness, owner, body_nodes = [], [], [], [0]
    for j, (tether, k) in enumerate(zip(system.tethers, counts, strict=True)):
        piece = tether.length / (k + 1)
        bead = tether.density * piece
        masses[-1] += 0.5 * bead
        masses += [bead] * k + [body_masses(system)[j + 1] + 0.5 * bead]
        rest += [piece] * (k + 1)
        stiffness += [tether.axial_stiffness] * (k + 1)
        owner += [j] * (k + 1)
        body_nodes.append(len(masses) - 1)
    return BeadChain(
        system,
        counts,
        np.array(masses, float),
        np.array(rest, float),
        np.array(stiffness, float),
        np.array(owner, int),
        np.array(body_nodes, int),
    )
