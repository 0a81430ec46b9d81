"""The bead model's relative equilibrium on a circular orbit: every node at rest in an Earth-centred
frame that turns at a constant rate w about the orbit normal.

In that frame (x through the centre of mass, y along-track, z the orbit normal: the orbital frame's
axes, origin at the Earth's centre) the nodes satisfy a(r, v = 0; w) = 0 (``dynamics.py``: segment
tensions, exact gravity, centrifugal force). The family of such equilibria is fixed by two
conditions: the chain's centre of mass at the orbit's radius R on the x axis (its y = 0; the
rotation about z is a symmetry, so one force equation, the total torque about z, is redundant).
The unknowns are the node positions and w, which differs from the mean motion sqrt(mu / R^3) of the
centre of mass at O((l/R)^2) (the gravity-gradient force on the chain). Solved by Gauss-Newton on
the exact (CasADi) Jacobian from the assumed-mode equilibrium mapped onto the beads.

A tether on a tension reel (``length_control = "tension"``) is at rest at the equilibrium, so the
chain is that of the system with every reel locked at its length (``variants.passive_system``): its
reel segment holds the tension the reel then holds, its input u0 on the beads. The reels act in the
linearisation (``truth.reel_linearisation``). A length law or a crawler moves the chain: no relative
equilibrium (refused).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol.analysis.equilibrium import equilibrium as design_equilibrium
from tethercontrol.errors import InputError, SolverError
from tethercontrol.model.plant import Model
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.variants import passive_system
from tethercontrol.truth.chain import BeadChain, bead_chain, supported
from tethercontrol.truth.dynamics import ChainSymbols
from tethercontrol.truth.initial import orbital_nodes
from tethercontrol.truth.reeling import reels_of

ROUND_OFF_STEPS = 16  # a Newton step below this many ulps of the node offsets ends the iteration


@dataclass(frozen=True)
class BeadEquilibrium:
    """The relative equilibrium (module docstring).

    Attributes
    ----------
    chain : BeadChain
        The discretisation.
    positions : numpy.ndarray
        Node positions in the rotating Earth-centred frame relative to ``origin`` [m], (nodes, 3).
    origin : numpy.ndarray
        (R, 0, 0): the centre of mass's place in that frame [m].
    rate : float
        The frame's rate w [rad/s].
    tension : numpy.ndarray
        Segment tensions [N], (segments,).
    stretch : numpy.ndarray
        Chord length minus unstretched length of every tether [m].
    residual : float
        The largest node acceleration left [m/s^2].
    reeled : TetheredSystem or None
        The system with its tension reels where it has any (``chain`` is then its locked form),
        else None.
    """

    chain: BeadChain
    positions: np.ndarray
    origin: np.ndarray
    rate: float
    tension: np.ndarray
    stretch: np.ndarray
    residual: float
    reeled: TetheredSystem | None = None

    @property
    def reel_tensions(self) -> dict[int, float]:
        """The tension [N] each tension reel holds, by 0-based tether: its reel segment's (the
        segment at the deployer), the reel's input u0 on the beads; empty without reels."""
        if self.reeled is None:
            return {}
        held = {}
        for j, tether in enumerate(self.reeled.tethers):
            if tether.length_control == "tension":
                segments = self.chain.tether_segments(j)
                held[j] = float(self.tension[segments[0] if tether.reel_alpha == 1.0 else segments[-1]])
        return held

    @property
    def state(self) -> np.ndarray:
        """x = [r; v = 0] in the rotating frame, relative to ``origin`` (node-major)."""
        return np.concatenate([self.positions.ravel(), np.zeros(self.positions.size)])

    def parameters(self, damping: float = 0.0) -> np.ndarray:
        """The dynamics' parameter vector at the equilibrium (``BeadChain.parameters``)."""
        return self.chain.parameters(damping, self.rate, self.origin)


@functools.cache
def static_functions(n_nodes: int) -> ca.Function:
    """(x, p) -> (a, da/dx, da/dw, tension): node accelerations relative to the frame, their exact
    Jacobians by the state and by the frame rate w = p[2], and the segment tensions."""
    sym = ChainSymbols(n_nodes)
    acceleration = ca.vec(sym.acceleration())
    return ca.Function(
        "bead_static",
        [sym.x, sym.p],
        [acceleration, ca.jacobian(acceleration, sym.x), ca.jacobian(acceleration, sym.w), sym.tension],
    )


def bead_equilibrium(
    system: TetheredSystem | Model, beads=20, *, tolerance: float = 1e-10, max_iterations: int = 30
) -> BeadEquilibrium:
    """The relative equilibrium of the bead model of a system on a circular orbit.

    Parameters
    ----------
    system
        The system, or its assumed-mode model (whose equilibrium is the first guess); its tethers of
        fixed length or on tension reels (module docstring).
    beads
        Beads per tether (``bead_chain``).
    tolerance
        Gauss-Newton stops when the largest node acceleration is below this [m/s^2], or when its
        step is at the round-off of the node offsets (:data:`ROUND_OFF_STEPS`).
    max_iterations
        Iterations allowed.

    Raises
    ------
    InputError
        The orbit is not circular (``orbit.eccentricity``), a tether follows a length law
        (``tethers[j].profile``), a crawler (``crawlers[k].body``), or ``beads`` / the system as for
        ``bead_chain`` (a reel's ``alpha`` as for ``simulate_beads``).
    SolverError
        Gauss-Newton did not converge, or a segment is slack at the solution.
    """
    model = system if isinstance(system, Model) else Model(system)
    system = model.system
    if not system.orbit.is_circular:
        raise InputError("orbit.eccentricity", "a relative equilibrium exists only on a circular orbit")
    reeled = tension_reeled(system)
    if reeled is not None:
        system = passive_system(reeled)
        model = Model(system)
    chain = bead_chain(system, beads)
    n = chain.n_nodes
    eq = design_equilibrium(model)
    rho, _ = orbital_nodes(model, chain, eq.state[: model.n_q], np.zeros(model.n_q))
    weights = chain.masses / chain.masses.sum()
    radius = system.orbit.a
    origin = np.array([radius, 0.0, 0.0])
    positions = rho - weights @ rho  # relative to the origin (R, 0, 0)
    rate = system.orbit.mean_motion
    evaluate = static_functions(n)
    converged = False
    for _ in range(max_iterations):
        x = np.concatenate([positions.ravel(), np.zeros(3 * n)])
        acceleration, by_state, by_rate, tension = (np.array(v) for v in evaluate(x, chain.parameters(0.0, rate, origin)))
        worst = float(np.max(np.abs(acceleration)))
        if converged or worst < tolerance:
            break
        # Constraints as accelerations (times w^2): the centre of mass at the origin (R, 0, 0), its y = 0.
        centre = weights @ positions
        residual = np.concatenate([acceleration.ravel(), rate**2 * centre[:2]])
        constraint = np.zeros((2, 3 * n + 1))
        constraint[0, 0 : 3 * n : 3] = rate**2 * weights
        constraint[1, 1 : 3 * n : 3] = rate**2 * weights
        jacobian = np.vstack([np.hstack([by_state[:, : 3 * n], by_rate]), constraint])
        step = np.linalg.lstsq(jacobian, -residual, rcond=None)[0]
        positions = positions + step[:-1].reshape(n, 3)
        rate += float(step[-1])
        # A step at the round-off of the positions: stiff segments (EA / (L0 m) large) turn that
        # round-off into accelerations above ``tolerance``, which no iteration can remove.
        converged = float(np.max(np.abs(step[:-1]))) <= ROUND_OFF_STEPS * np.finfo(float).eps * float(np.max(np.abs(positions)))
    else:
        raise SolverError(
            f"bead equilibrium: Gauss-Newton did not converge in {max_iterations} iterations (residual {worst:.3e} m/s^2)"
        )
    tension = tension.ravel()
    if np.any(tension <= 0.0):
        raise SolverError(f"bead equilibrium: segment {int(np.argmin(tension)) + 1} is slack at the solution")
    chords = np.linalg.norm(positions[chain.body_nodes[1:]] - positions[chain.body_nodes[:-1]], axis=1)
    stretch = chords - np.array([t.length for t in system.tethers])
    return BeadEquilibrium(chain, positions, origin, rate, tension, stretch, worst, reeled)


def tension_reeled(system: TetheredSystem) -> TetheredSystem | None:
    """``system`` where some tether is on a tension reel (and none follows a law, no crawler),
    None where every tether has a fixed length; an InputError naming the field that moves the chain
    (module docstring)."""
    if not any(tether.varies_in_length for tether in system.tethers):
        return None
    supported(system, reeling=True)
    reels_of(system, (1,) * system.n_tethers)  # a reel's alpha the beads take
    if system.crawlers:
        raise InputError(
            "crawlers[1].body",
            f"a crawler moves the chain (body {system.crawlers[0].body}): no relative equilibrium; it runs in simulate_beads",
        )
    for j, tether in enumerate(system.tethers, start=1):
        if tether.profile is not None:
            raise InputError(
                f"tethers[{j}].profile", "a length law moves the chain: no relative equilibrium; it runs in simulate_beads"
            )
    return system
