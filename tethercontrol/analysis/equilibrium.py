"""Stationkeeping equilibrium on a circular orbit: every chord along the local vertical, static stretches
balancing the gravity-gradient tension, and the nominal reel tension of tension-controlled tethers.

Solved by Newton's method on the exact (CasADi) Jacobian of f(q, 0, u) = 0 from a rigid-chain
initial guess. The unknowns are q, except that a tension-controlled tether keeps its nominal length and
its reel tension u_j is solved for instead.

Every simulation starts from, and every controller is designed about, the equilibrium of the
system's stationkeeping version (:func:`reference_system`); :func:`reference_equilibrium` gives it,
kept with the model (``Model.cached``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tethercontrol import checks
from tethercontrol.errors import InputError, SolverError
from tethercontrol.model.plant import Model, model_of
from tethercontrol.model.surface import require_above_surface
from tethercontrol.renamed import renamed, warn_renamed
from tethercontrol.system.definition import InitialConditions, TetheredSystem
from tethercontrol.system.inputs import driven_crawlers
from tethercontrol.system.parameters import parameter_table, structure_of
from tethercontrol.system.validation import SystemDefinitionError
from tethercontrol.system.variants import reference_system


class EquilibriumError(SolverError):
    """Newton did not converge; ``last`` holds the last iterate of q (named)."""

    def __init__(self, message: str, last: dict[str, float]):
        super().__init__(message)
        self.last = last


@dataclass(frozen=True)
class Equilibrium:
    """The stationkeeping equilibrium of a system (:func:`equilibrium`).

    Attributes
    ----------
    system : TetheredSystem
        The system it belongs to.
    state : numpy.ndarray
        x = [q; q'] at equilibrium [SI], q in model order (``coordinate_names``), q' = 0; ``q``
        gives q by name. (``vector``, the old name of q alone, is deprecated.)
    inputs : numpy.ndarray
        The nominal inputs [N]: the reel tension of every tension-controlled tether, zero thrust.
    coordinate_names : tuple of str
        Coordinate names (docs/conventions.md); ``names`` is its old, deprecated name.
    stretch : numpy.ndarray
        Static stretch of every tether [m].
    tension : numpy.ndarray
        Tension of every tether at its lower end, s = 0 [N] (for a rigid tether: the constraint force).
    tension_upper : numpy.ndarray
        Tension of every tether at its upper end, s = 1 [N].
    residual : float
        The largest Newton residual, as an acceleration [m/s^2].
    hamiltonian : float
        The Hamiltonian (the Jacobi integral) there [J], as in simulation results.
    """

    system: TetheredSystem
    state: np.ndarray
    inputs: np.ndarray
    coordinate_names: tuple[str, ...]
    stretch: np.ndarray
    tension: np.ndarray
    tension_upper: np.ndarray
    residual: float
    hamiltonian: float

    @property
    def q(self) -> dict[str, float]:
        """q at equilibrium by coordinate name [rad, m]."""
        return dict(zip(self.coordinate_names, self.state.tolist(), strict=False))

    names = renamed("names", "coordinate_names")

    @property
    def vector(self) -> np.ndarray:
        """Deprecated: q alone, ``state[:n_q]``."""
        warn_renamed("Equilibrium", "vector", "state[:n_q]")
        return self.state[: len(self.coordinate_names)]

    @property
    def orbital_rate(self) -> float:
        """Omega_c of the circular orbit [rad/s]."""
        return self.system.orbit.mean_motion

    def to_dict(self) -> dict:
        """JSON-ready (the ``equilibrium --json`` output): ``system``, ``orbital_rate`` [rad/s], ``q``
        (name -> value [SI]), ``stretch`` [m] and ``tension`` [N, s = 0] per tether, ``hamiltonian`` [J]."""
        return {
            "system": self.system.name,
            "orbital_rate": self.orbital_rate,
            "q": self.q,
            "stretch": self.stretch.tolist(),
            "tension": self.tension.tolist(),
            "hamiltonian": self.hamiltonian,
        }

    def to_dataframe(self):
        """One row per tether (index ``tether``, 1-based): unstretched ``length`` [m], ``stretch`` [m],
        ``tension`` at s = 0 and ``tension_upper`` at s = 1 [N]."""
        import pandas as pd

        rows = {
            "length": [t.length for t in self.system.tethers],
            "stretch": self.stretch,
            "tension": self.tension,
            "tension_upper": self.tension_upper,
        }
        return pd.DataFrame(rows, index=pd.RangeIndex(1, self.system.n_tethers + 1, name="tether"))

    def plot(self):
        """A matplotlib Figure: static stretch [m] and tension at both ends [N] of every tether."""
        import matplotlib.pyplot as plt

        tethers = np.arange(1, self.system.n_tethers + 1)
        fig, (stretch, tension) = plt.subplots(1, 2, figsize=(8, 3.2))
        stretch.bar(tethers, self.stretch)
        stretch.set_ylabel("stretch [m]")
        tension.bar(tethers - 0.2, self.tension, width=0.4, label="s = 0")
        tension.bar(tethers + 0.2, self.tension_upper, width=0.4, label="s = 1")
        tension.set_ylabel("tension [N]")
        tension.legend(fontsize=7)
        for ax in (stretch, tension):
            ax.set_xlabel("tether")
            ax.set_xticks(tethers)
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle(f"{self.system.name}: stationkeeping equilibrium")
        fig.tight_layout()
        return fig


def held_coordinates(model: Model) -> list[tuple[int, float, int]]:
    """The coordinates an equilibrium holds at their nominal value while it solves for an input
    instead: (q index, value, input index) for every reel length (at its length, the reel tension
    solved) and every driven crawler (at s = 0, the drive force solved)."""
    held = []
    for k, j in enumerate(model.tension_tethers):
        held.append((model.coordinates.tethers[j - 1].length, model.system.tethers[j - 1].length, k))
    for body in driven_crawlers(model.system):
        held.append((model.coordinates.index(f"crawler_{body}"), 0.0, model.input_names.index(f"drive_{body}")))
    return held


def _initial_guess(model: Model) -> np.ndarray:
    """Rigid vertical chain: tension at mid-tether = 3 Omega^2 (first moment of the mass above), stretch T l / EA."""
    system = model.system
    n = system.orbit.mean_motion
    heights = [0.0]
    for tether in system.tethers:
        heights.append(heights[-1] + tether.length)
    masses = [b.mass for b in system.bodies]
    held = system.infinite_body
    if held is not None:
        origin = heights[held - 1]
    else:
        moment = sum(m * h for m, h in zip(masses, heights, strict=False)) + sum(
            t.density * t.length * (heights[j] + t.length / 2) for j, t in enumerate(system.tethers)
        )
        origin = moment / system.total_mass
    x = np.array(heights) - origin
    guess = np.zeros(model.n_q)
    for j, tether in enumerate(system.tethers):
        mid = 0.5 * (x[j] + x[j + 1])
        if mid >= 0:  # tension from everything above the tether's middle
            load = sum(m * x[i] for i, m in enumerate(masses) if i > j and np.isfinite(m))
            load += sum(t.density * t.length * 0.5 * (x[k] + x[k + 1]) for k, t in enumerate(system.tethers) if k > j)
        else:  # everything below pulls down
            load = -sum(m * x[i] for i, m in enumerate(masses) if i <= j and np.isfinite(m))
            load -= sum(t.density * t.length * 0.5 * (x[k] + x[k + 1]) for k, t in enumerate(system.tethers) if k < j)
        load += tether.density * tether.length / 2 * abs(mid)
        tension = 3.0 * n * n * max(load, 0.0)
        sl = model.coordinates.tethers[j]
        if sl.xi:
            guess[sl.xi[0]] = tension * tether.length / tether.axial_stiffness
        if sl.length is not None:
            guess[sl.length] = tether.length
    return guess


def equilibrium(system: TetheredSystem | Model, *, tolerance: float = 1e-10, max_iterations: int = 50) -> Equilibrium:
    """The stationkeeping equilibrium of a system on a circular orbit (module docstring).

    Parameters
    ----------
    system
        The system, or its model (the model is built when a system is given).
    tolerance
        Newton stops when the largest residual, scaled to an acceleration, is below this [m/s^2].
    max_iterations
        Newton iterations allowed.

    Returns
    -------
    Equilibrium
        q, nominal reel tensions, stretches and tensions at the equilibrium.

    Raises
    ------
    SystemDefinitionError
        The orbit is elliptic, a tether has a prescribed length law, a tether is not in tension
        at the equilibrium (too soft for its load), or a body or tether point is below the surface
        (``surface.py``); the message names the field.
    EquilibriumError
        Newton did not converge; ``error.last`` holds the last iterate.
    """
    tolerance = checks.positive_number(tolerance, "tolerance")
    max_iterations = checks.integer(max_iterations, "max_iterations", 1)
    model = model_of(system)
    system = model.system
    if not system.orbit.is_circular:
        raise SystemDefinitionError("orbit.eccentricity", "a stationkeeping equilibrium exists only on a circular orbit")
    for k, crawler in enumerate(system.crawlers, start=1):
        if not crawler.driven:
            raise SystemDefinitionError(
                f"crawlers[{k}].profile",
                f"crawler {crawler.body} moves by a law of s(t), which has no equilibrium; "
                "use driven = true (its drive force holds it) or the system without it",
            )
    for j, tether in enumerate(system.tethers, start=1):
        if tether.length_control == "prescribed":
            raise SystemDefinitionError(
                f"tethers[{j}].length_control", "a prescribed length law has no equilibrium; use 'fixed' or 'tension'"
            )
    q0 = _initial_guess(model)
    held = held_coordinates(model)
    length_index = [slot for slot, _, _ in held]
    nominal_lengths = np.array([value for _, value, _ in held])
    input_index = [k for _, _, k in held]

    def unpack(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, u = z.copy(), np.zeros(model.n_u)
        for k, idx in enumerate(length_index):
            q[idx], u[input_index[k]] = nominal_lengths[k], z[idx]
        return q, u

    # Residual rows scaled by 1/diag(M): the tolerance is on accelerations [SI].
    rest, no_input = np.zeros(model.n_q), np.zeros(model.n_u)
    scale = 1.0 / model.jacobian_arrays(q0, rest, rest, no_input, wrt="a", diagonal=True)["a"]
    wanted = "qu" if length_index else "q"

    def equations(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # At rest: f = -R, K = -dR/dq, B = -dR/du (model.static); scaled in place (a fresh n_q x n_q
        # array costs its first touch: 1.3 s at 1,001 bodies).
        q, u = unpack(z)
        residual = model.residual.numeric(q, rest, rest, u, 0.0, 0.0)[0]
        jacobians = model.jacobian_arrays(q, rest, rest, u, wrt=wanted)
        jacobian = jacobians["q"]
        for k, idx in enumerate(length_index):
            jacobian[:, idx] = jacobians["u"][:, input_index[k]]  # the unknown in a held slot is its input
        jacobian *= -scale[:, None]
        return -scale * residual.ravel(), jacobian

    start = q0.copy()
    for idx in length_index:
        start[idx] = 0.0  # reel tension guess refined by Newton
    iterate = start
    norm = np.inf
    for _ in range(max_iterations):
        value, jacobian = equations(iterate)
        norm = float(np.max(np.abs(value)))
        if norm < tolerance:
            break
        iterate = iterate + np.linalg.solve(jacobian, -value)
    else:
        raise EquilibriumError(
            f"equilibrium: Newton did not converge in {max_iterations} iterations (residual {norm:.3e} m/s^2)",
            dict(zip(model.coordinate_names, iterate.tolist(), strict=False)),
        )
    q_eq = iterate.copy()
    inputs = np.zeros(model.n_u)
    for k, idx in enumerate(length_index):
        inputs[input_index[k]] = iterate[idx]
        q_eq[idx] = nominal_lengths[k]
    zero = np.zeros(model.n_q)
    tension = np.array(model.tether_tension(q_eq, zero, zero, inputs, 0.0, 0.0))
    _require_tension(system, tension, np.array(model.stretches(q_eq)).ravel())
    require_above_surface(model, q_eq, system.orbit, "at the stationkeeping equilibrium")
    return Equilibrium(
        system=system,
        state=np.concatenate([q_eq, np.zeros(model.n_q)]),
        inputs=inputs,
        coordinate_names=model.coordinate_names,
        stretch=np.array(model.stretches(q_eq)).ravel(),
        tension=tension[:, 0],
        tension_upper=tension[:, -1],
        residual=norm,
        hamiltonian=float(model.hamiltonian(q_eq, np.zeros(model.n_q), 0.0)),
    )


def equilibrium_of(model: Model, eq: object, field: str = "eq") -> Equilibrium:
    """``eq``, after checking that it is the equilibrium of ``model``'s system: same structure and
    the same numbers (an equilibrium of another system, even of the same shape, is another point)."""
    checks.instance(eq, field, Equilibrium, "the Equilibrium of this model (tc.equilibrium(model)) or None")
    if structure_of(eq.system) != model.structure:
        raise InputError(
            field,
            f"is the equilibrium of a system of another structure ({eq.system.name!r}); compute it with tc.equilibrium(model)",
        )
    differing = [
        (name, value, mine) for (name, value), mine in zip(parameter_table(eq.system), model.p, strict=True) if value != mine
    ]
    if differing:
        name, value, mine = differing[0]
        raise InputError(
            field,
            f"is the equilibrium of another system: {name} = {value:.6g} there, {mine:.6g} in this model"
            f"{f' (and {len(differing) - 1} more)' if len(differing) > 1 else ''}; compute it with tc.equilibrium(model)",
        )
    return eq  # type: ignore[return-value]


def _require_tension(system: TetheredSystem, tension: np.ndarray, stretch: np.ndarray) -> None:
    """A tether can only pull: an equilibrium with any point of any tether in compression (tension
    [N], tethers x points s = 0..1, below zero) is no equilibrium of the physical system."""
    for j, along in enumerate(tension, start=1):
        if along.min() < 0.0:
            point = int(np.argmin(along))
            tether = system.tethers[j - 1]
            raise SystemDefinitionError(
                f"tethers[{j}]",
                f"not in tension at the stationkeeping equilibrium (tension {along[point]:.4g} N at s = "
                f"{point / (len(along) - 1):.2f}, stretch {stretch[j - 1]:.6g} m of {tether.length:.6g} m): a tether "
                f"can only pull; is axial_stiffness = {tether.axial_stiffness:.6g} N right for its load?",
            )


def reference_equilibrium(model: Model) -> tuple[Model, Equilibrium]:
    """The stationkeeping model and its equilibrium, cached on ``model`` so that repeated simulations
    and controller set-ups do not rebuild them.

    Parameters
    ----------
    model
        The model of any system.

    Returns
    -------
    tuple of (Model, Equilibrium)
        The model of :func:`reference_system` (``model`` itself when it already is one) and its
        equilibrium.
    """

    def build() -> tuple[Model, Equilibrium]:
        reference_spec = reference_system(model.system)
        same = dataclasses.replace(model.system, initial=InitialConditions()) == reference_spec
        reference = model if same else Model(reference_spec)
        return reference, equilibrium(reference)

    return model.cached("reference", build)
