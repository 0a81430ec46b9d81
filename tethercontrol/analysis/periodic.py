"""Periodic librations on an elliptic orbit: ``tc.periodic_orbit(model)``, ``tc.periodic_branch``.

On an eccentric orbit there is no equilibrium; the motion that continues the circular-orbit
stationkeeping equilibrium is periodic with the orbit's period T = 2 pi / n. It is found by
shooting, x(T; x0) = x0, with a Newton iteration on the exact monodromy (``flowmap.py``), in the
in-plane part of the state only (the orbital plane is a mirror symmetry of the model), and
continued in the eccentricity from e = 0 by pseudo-arclength continuation with Broyden updates,
which follows the branch around folds. Residuals are weighted: angles in rad, displacements as
fractions of their tether's length, rates per radian of mean anomaly. The method, its choices and
why (the singular out-of-plane multiplier, the residual weights): docs/decisions.md, "Periodic
orbits". Results: ``periodic_results.py``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.equilibrium import equilibrium
from tethercontrol.analysis.flowmap import FlowMap
from tethercontrol.analysis.linear import damping_coefficient, linearize_at
from tethercontrol.analysis.periodic_results import Branch, BranchPoint, PeriodicOrbit, PeriodicOrbitError, error_norm
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model, model_of
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.orbit import Orbit
from tethercontrol.system.validation import SystemDefinitionError
from tethercontrol.system.variants import reference_system

IN_PLANE = ("theta", "length", "xi", "eta")
FIRST_STEP = 0.05
MAX_STEP = 0.1
MIN_STEP = 1e-5
MAX_CORRECTIONS = 8
MAX_POINTS = 400
DIFFERENCE_STEP = 1e-4  # in e, for the first dG/de
RETURN_TO_CIRCULAR = 1e-3  # a returning branch that stalls below this e has reached e = 0
SYMMETRY_TOLERANCE = 1e-9  # out-of-plane state after one orbit from an in-plane one


def in_plane_states(model: Model) -> np.ndarray:
    """Indices into x = [q; q'] of the in-plane coordinates and their rates."""
    positions = [k for k, name in enumerate(model.coordinate_names) if name.split("_")[0] in IN_PLANE]
    return np.array(positions + [model.n_q + k for k in positions])


class Family:
    """The flow maps of one system over the eccentricity, around its circular-orbit equilibrium."""

    def __init__(self, system: TetheredSystem, tolerance: float):
        for j, tether in enumerate(system.tethers, start=1):
            if tether.length_control == "prescribed":
                raise SystemDefinitionError(
                    f"tethers[{j}].length_control",
                    "a prescribed length law is not periodic with the orbit; use 'fixed'",
                )
        self.system = system
        self.tolerance = tolerance
        self.reference = Model(reference_system(system))
        self.equilibrium = equilibrium(self.reference)
        damped = system.structural_damping_ratio > 0.0
        self.damping = damping_coefficient(self.reference, self.equilibrium) if damped else 0.0
        self.inputs = self.equilibrium.inputs
        self.plane = in_plane_states(self.reference)
        self._flows: dict[float, FlowMap] = {}

    def flow(self, eccentricity: float, model: Model | None = None) -> FlowMap:
        """The flow map at ``eccentricity`` (``model``: the one to use for it, if already built)."""
        if eccentricity not in self._flows:
            self._flows[eccentricity] = _flow_at(self, eccentricity, model)
        return self._flows[eccentricity]

    def embed(self, z: np.ndarray) -> np.ndarray:
        y = np.zeros(2 * self.reference.n_q)
        y[self.plane] = z
        return y

    def residual(self, z: np.ndarray, eccentricity: float) -> np.ndarray:
        """G(z, e) = z(T) - z(0), scaled variables."""
        end = self.flow(eccentricity).end(self.embed(z))
        outside = np.delete(end, self.plane)
        if np.abs(outside).max(initial=0.0) > SYMMETRY_TOLERANCE:
            raise RuntimeError(f"periodic orbit: the motion left the orbital plane ({np.abs(outside).max():.2e})")
        return end[self.plane] - z

    def monodromy(self, z: np.ndarray, eccentricity: float) -> np.ndarray:
        """dy(2 pi)/dy(0) (scaled variables), every direction."""
        return self.flow(eccentricity).sensitivities(self.embed(z))[1]

    def start(self) -> tuple[np.ndarray, np.ndarray]:
        """z at the equilibrium and the exact dG/dz there, from the Eq. (31) model."""
        import scipy.linalg

        model, eq = self.reference, self.equilibrium
        lin = linearize_at(model, eq.state[: model.n_q], u=eq.inputs, damping_coefficient=self.damping)
        flow = self.flow(0.0, model)
        scaled = lin.A / flow.rate * flow.scale[None, :] / flow.scale[:, None]
        transition = scipy.linalg.expm(2.0 * math.pi * scaled)
        z = flow.to_scaled(lin.state)[self.plane]
        return z, transition[np.ix_(self.plane, self.plane)] - np.eye(len(self.plane))

    def weights(self) -> np.ndarray:
        """Weight of each in-plane unknown in the residual and the arclength (module docstring)."""
        per_q = coordinate_weights(self.reference)
        return np.concatenate([per_q, per_q])[self.plane]


def coordinate_weights(model: Model) -> np.ndarray:
    """1/rad for angles, 1/l_j [1/m] for the lengths and modal amplitudes of tether j."""
    weights = np.ones(model.n_q)
    for k in range(model.n_q):
        prefix, tether = model.coordinates.kind_of(k)
        if prefix not in ("theta", "phi"):
            weights[k] = 1.0 / model.system.tethers[tether - 1].length
    return weights


def state_deviation(model: Model, a: np.ndarray, b: np.ndarray) -> float:
    """max_i w_i |a_i - b_i| for states [q; q'], SI, in the residual measure of the module
    docstring (rates per radian of mean anomaly)."""
    weights = coordinate_weights(model)
    scale = np.concatenate([weights, weights / model.system.orbit.mean_motion])
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)) * scale))


def _flow_at(family: Family, eccentricity: float, model: Model | None = None) -> FlowMap:
    """The flow map on the orbit of ``family.system`` with eccentricity ``eccentricity`` (same
    semi-major axis, true anomaly at t = 0 and mu). A model per eccentricity is only a parameter
    vector: the models of one structure share their Functions (an elliptic orbit and the circular one
    at e = 0 are two structures)."""
    if model is None:
        model = Model(dataclasses.replace(family.reference.system, orbit=with_eccentricity(family.system.orbit, eccentricity)))
    return FlowMap(model, family.inputs, family.damping, family.tolerance)


def with_eccentricity(orbit: Orbit, eccentricity: float) -> Orbit:
    """An orbit with another eccentricity.

    Parameters
    ----------
    orbit
        The orbit whose semi-major axis [m], true anomaly at t = 0 [rad] and mu [m^3/s^2] are kept.
    eccentricity
        The new eccentricity, in [0, 0.9).

    Returns
    -------
    Orbit
        The orbit; at e = 0 in the circular form (``radius``), which the model requires.
    """
    if eccentricity == 0.0:
        return Orbit(radius=orbit.a, true_anomaly=orbit.true_anomaly, mu=orbit.mu, surface_radius=orbit.surface_radius)
    return Orbit(
        semi_major_axis=orbit.a,
        eccentricity=eccentricity,
        true_anomaly=orbit.true_anomaly,
        mu=orbit.mu,
        surface_radius=orbit.surface_radius,
    )


def _broyden(jacobian: np.ndarray, step: np.ndarray, change: np.ndarray) -> np.ndarray:
    """Broyden's update of J so that J step = change."""
    return jacobian + np.outer(change - jacobian @ step, step) / float(step @ step)


class _Continuation:
    """Pseudo-arclength continuation of G(z, e) = 0 from the equilibrium (module docstring)."""

    def __init__(self, family: Family, tolerance: float, max_step: float):
        self.family = family
        self.tolerance = tolerance
        self.max_step = max_step
        self.weight = np.append(family.weights(), 1.0)  # last entry: e
        z0, g_z = family.start()
        g_e = self._first_parameter_derivative(z0)
        self.jacobian = np.column_stack([g_z, g_e])
        self.points = [np.append(z0, 0.0)]
        self.tangent = self._null_tangent()
        self.branch = Branch(family.system, family=family)
        self.branch.points.append(BranchPoint(0.0, family.flow(0.0).to_si(family.embed(z0)), None, 0))

    def _first_parameter_derivative(self, z0: np.ndarray) -> np.ndarray:
        """dG/de at e = 0 by the one-sided second-order difference (e cannot be negative)."""
        h = DIFFERENCE_STEP
        g0 = self.family.residual(z0, 0.0)
        g1, g2 = self.family.residual(z0, h), self.family.residual(z0, 2.0 * h)
        return (-3.0 * g0 + 4.0 * g1 - g2) / (2.0 * h)

    def _null_tangent(self) -> np.ndarray:
        """Unit (weighted) null vector of [dG/dz, dG/de], pointing to increasing e."""
        scaled = self.jacobian / self.weight[None, :]
        vector = np.linalg.svd(scaled)[2][-1] / self.weight
        vector /= np.linalg.norm(vector * self.weight)
        return vector if vector[-1] > 0 else -vector

    def _correct(self, guess: np.ndarray, anchor: np.ndarray, direction: np.ndarray | None) -> tuple[np.ndarray, int] | None:
        """Quasi-Newton from ``guess`` on G = 0 and, with a ``direction``, the arclength condition
        direction . W^2 (X - anchor) = 0; with no direction e stays at guess[-1]. None if it fails."""
        x = guess.copy()
        m = len(x) - 1
        g = self.family.residual(x[:m], x[-1])
        for iteration in range(1, MAX_CORRECTIONS + 1):
            if direction is None:
                step = np.append(np.linalg.solve(self.jacobian[:, :m], -g), 0.0)
            else:
                rows = np.vstack([self.jacobian, direction * self.weight**2])
                rhs = np.append(-g, -float(direction * self.weight**2 @ (x - anchor)))
                step = np.linalg.solve(rows, rhs)
            trial = x + step
            if trial[-1] < 0.0 or not np.all(np.isfinite(trial)):
                return None
            try:
                g_new = self.family.residual(trial[:m], trial[-1])
            except RuntimeError:  # the integrator failed: the step went too far
                return None
            self.jacobian = _broyden(self.jacobian, step, g_new - g)
            x, g = trial, g_new
            if error_norm(g, self.weight[:m]) <= self.tolerance:
                return x, iteration
        return None

    def exact(self, point: np.ndarray) -> np.ndarray:
        """The monodromy at ``point`` (scaled variables); its in-plane block refreshes dG/dz."""
        m = len(point) - 1
        monodromy = self.family.monodromy(point[:m], point[-1])
        plane = self.family.plane
        self.jacobian[:, :m] = monodromy[np.ix_(plane, plane)] - np.eye(m)
        return monodromy

    def record(self, point: np.ndarray, corrections: int, with_monodromy: bool) -> None:
        family = self.family
        flow = family.flow(point[-1])
        monodromy = flow.sensitivity_to_si(self.exact(point)) if with_monodromy else None
        state = flow.to_si(family.embed(point[:-1]))
        self.branch.points.append(BranchPoint(float(point[-1]), state, monodromy, corrections))

    def step(self, length: float, target: float | None) -> tuple[np.ndarray, int] | None:
        """One predictor-corrector step of weighted arclength ``length``; with a ``target`` the step
        lands on e = target (natural parameter) when the prediction would pass it."""
        last = self.points[-1]
        predicted = last + length * self.tangent
        if target is not None and self.tangent[-1] > 0 and predicted[-1] >= target:
            fraction = (target - last[-1]) / (predicted[-1] - last[-1])
            guess = last + fraction * (predicted - last)
            guess[-1] = target
            return self._correct(guess, guess, None)
        if predicted[-1] < 0.0:
            return None
        return self._correct(predicted, predicted, self.tangent)

    def accept(self, point: np.ndarray) -> None:
        previous = self.points[-1]
        secant = (point - previous) / np.linalg.norm((point - previous) * self.weight)
        if secant[-1] * self.tangent[-1] < 0.0:
            self.branch.folds.append(self._fold_eccentricity(point))
        self.tangent = secant
        self.points.append(point)

    def _fold_eccentricity(self, point: np.ndarray) -> float:
        """The largest (or smallest) e of the parabola through the last three points against arclength."""
        points = [*self.points[-2:], point]
        if len(points) < 3:
            return float(max(p[-1] for p in points))
        s = np.cumsum([0.0] + [float(np.linalg.norm((b - a) * self.weight)) for a, b in zip(points, points[1:], strict=False)])
        e = np.array([p[-1] for p in points])
        c2, c1, c0 = np.polyfit(s, e, 2)
        if c2 == 0.0:
            return float(e[1])
        apex = -c1 / (2.0 * c2)
        return float(c0 + c1 * apex + c2 * apex**2) if s[0] <= apex <= s[-1] else float(e[np.argmax(np.abs(e - e[0]))])


def periodic_branch(
    system: TetheredSystem,
    stop: float | None = None,
    *,
    monodromy: bool = True,
    tolerance: float = 1e-10,
    integrator_tolerance: float = 1e-14,
    max_step: float = MAX_STEP,
    max_points: int = MAX_POINTS,
    progress: bool = False,
) -> Branch:
    """Continue the periodic solution from the circular-orbit equilibrium in the eccentricity
    (module docstring).

    Parameters
    ----------
    system
        The system; the orbit's other elements (semi-major axis, true anomaly at t = 0, mu) are its.
    stop
        Continue to e = ``stop``, which must be reached before any fold; None: as far as the branch
        goes, past folds, until e returns to 0, ``max_points`` points or the solver fails.
    monodromy
        Compute the monodromy at every point (the stability chart); otherwise only at ``stop``.
    tolerance
        Bound on the shooting residual (module docstring's measure: rad, fractions of a tether's
        length, per radian of mean anomaly).
    integrator_tolerance
        CVODES' relative and absolute tolerance in the scaled variables (sensitivities a tenth).
    max_step
        Largest weighted arclength step.
    max_points
        Most branch points.
    progress
        Show a progress bar (tqdm, on stderr) over the eccentricity reached, with the points and
        the corrector iterations so far.

    Returns
    -------
    Branch
        The points from e = 0 in arclength order, the folds, and ``end``: why it stopped.

    Raises
    ------
    PeriodicOrbitError
        ``stop`` is not reached (a fold before it, or the solver fails); it names the eccentricity.
    ValueError
        ``stop`` outside [0, 0.9), or a tether with a prescribed length law.
    """
    tolerance, integrator_tolerance, max_step = _continuation_options(tolerance, integrator_tolerance, max_step, progress)
    max_points = checks.integer(max_points, "max_points", 1)
    checks.boolean(monodromy, "monodromy")
    checks.instance(system, "system", TetheredSystem, "a TetheredSystem (tc.load_system(path))")
    if stop is not None and not 0.0 <= checks.finite_number(stop, "stop") < 0.9:
        raise InputError("stop", f"must be an eccentricity in [0, 0.9) (got {stop})")
    family = Family(system, integrator_tolerance)
    return _continue(family, stop, monodromy, tolerance, max_step, max_points, progress)


def _continuation_options(tolerance, integrator_tolerance, max_step, progress) -> tuple[float, float, float]:
    """The continuation's tolerances and step, each finite and > 0, and ``progress`` a bool."""
    checks.boolean(progress, "progress")
    return (
        checks.positive_number(tolerance, "tolerance"),
        checks.positive_number(integrator_tolerance, "integrator_tolerance"),
        checks.positive_number(max_step, "max_step"),
    )


def _require_fixed_lengths(system: TetheredSystem) -> None:
    """A reel held at its nominal tension leaves the length statically unstable in the gravity gradient
    (a real eigenvalue of about 1.27 Omega on a dumbbell: a Floquet multiplier of ~3e3 per orbit), and
    the continuation from the circular orbit fails there (docs/validation.md, section 11): said before
    any work. On the circular orbit itself the periodic solution is the equilibrium, which is fine."""
    for j, tether in enumerate(system.tethers, start=1):
        if tether.length_control == "tension":
            raise SystemDefinitionError(
                f"tethers[{j}].length_control",
                "periodic solutions on an elliptic orbit are continued for fixed lengths only: a reel held at "
                "constant tension makes the length unstable; lock the reel ('fixed') or close its loop first",
            )


def _continue(
    family: Family, stop: float | None, monodromy: bool, tolerance: float, max_step: float, max_points: int, progress: bool
) -> Branch:
    if stop is not None and not 0.0 <= stop < 0.9:
        raise ValueError(f"orbit.eccentricity: must be in [0, 0.9) (got {stop})")
    if stop != 0.0:
        _require_fixed_lengths(family.system)
    from tqdm.auto import tqdm  # loaded on first use

    # Shown at once: the first point (the monodromy at e = 0) can take minutes on a large system.
    bar = tqdm(total=stop, desc=f"{family.system.name}: periodic branch, e", disable=not progress, leave=False)
    bar.set_postfix_str(f"{2 * family.reference.n_q} states, starting at the circular-orbit equilibrium")
    try:
        return _walk(family, stop, monodromy, tolerance, max_step, max_points, bar)
    finally:
        bar.close()


def _walk(family: Family, stop: float | None, monodromy: bool, tolerance: float, max_step: float, max_points: int, bar) -> Branch:
    walk = _Continuation(family, tolerance, max_step)
    branch = walk.branch
    if monodromy or stop == 0.0:
        state = branch.points[0].state
        branch.points[0] = BranchPoint(0.0, state, family.flow(0.0).sensitivity_to_si(walk.exact(walk.points[0])), 0)
    if stop == 0.0:
        branch.end = "reached e = 0"
        return branch
    length = min(FIRST_STEP, max_step)
    while len(branch.points) < max_points:
        outcome = walk.step(length, stop)
        if outcome is None:
            if length / 2.0 < MIN_STEP:
                e = float(walk.points[-1][-1])
                if stop is None and walk.tangent[-1] < 0.0 and e < RETURN_TO_CIRCULAR:
                    # On a circular orbit T-periodic solutions come in families (any time shift):
                    # the shooting Jacobian is singular there, so a branch that returns ends.
                    branch.end = f"the branch returns to the circular orbit (last point e = {e:.3g})"
                    return branch
                branch.end = f"the solver failed to continue the branch beyond e = {e:.6g}"
                if stop is not None:
                    raise PeriodicOrbitError(f"periodic orbit: {branch.end} (asked for e = {stop:g})", e, branch)
                return branch
            length /= 2.0
            continue
        point, corrections = outcome
        walk.accept(point)
        bar.n = round(float(point[-1]), 6)
        bar.set_postfix(points=len(branch.points) + 1, corrections=corrections, refresh=True)
        reached = stop is not None and point[-1] == stop
        walk.record(point, corrections, monodromy or reached)
        if stop is not None and branch.folds:
            fold = branch.folds[0]
            branch.end = f"the branch turns back at a fold at e = {fold:.6g}"
            raise PeriodicOrbitError(f"periodic orbit: {branch.end}, before e = {stop:g}", fold, branch)
        if reached:
            branch.end = f"reached e = {stop:g}"
            return branch
        if corrections <= 3:
            length = min(1.5 * length, max_step)
        elif corrections >= 6:
            length /= 2.0
    branch.end = f"stopped after {max_points} points at e = {branch.points[-1].eccentricity:.6g}"
    return branch


def periodic_orbit(
    model: Model | TetheredSystem,
    *,
    tolerance: float = 1e-10,
    integrator_tolerance: float = 1e-14,
    max_step: float = MAX_STEP,
    progress: bool = False,
) -> PeriodicOrbit:
    """The periodic solution with the orbit's period that continues the circular-orbit
    stationkeeping equilibrium (module docstring).

    Constant inputs: the equilibrium's nominal reel tensions, zero thrust; structural damping as in
    :func:`tethercontrol.sim.simulator` (on when the system has a damping ratio).

    Parameters
    ----------
    model
        The model (or system) on its elliptic (or circular) orbit.
    tolerance, integrator_tolerance, max_step, progress
        As in :func:`periodic_branch`.

    Returns
    -------
    PeriodicOrbit
        x(0) = [q; q'], SI, at t = 0 (the orbit's epoch), the monodromy dx(T)/dx(0) (SI) and the
        branch it was continued along.

    Raises
    ------
    PeriodicOrbitError
        The branch ends at a fold, or the solver fails, before the model's eccentricity; the
        message and ``eccentricity`` name where.
    """
    tolerance, integrator_tolerance, max_step = _continuation_options(tolerance, integrator_tolerance, max_step, progress)
    model = model_of(model, "model")
    target = model.system.orbit.eccentricity
    family = Family(model.system, integrator_tolerance)
    family.flow(target, model)  # the caller's model serves the target eccentricity
    branch = _continue(family, target, False, tolerance, max_step, MAX_POINTS, progress)
    return branch.orbit(len(branch.points) - 1)
