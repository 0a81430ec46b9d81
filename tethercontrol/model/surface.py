"""The surface of the attracting body: no body and no tether point may be below it.

A point at (X, Y, Z) in the orbital frame (origin at the centre of mass, X along the local vertical)
is at the distance r = sqrt((R_c + X)^2 + Y^2 + Z^2) from the Earth's centre, R_c the orbit radius of
the centre of mass; along the local vertical that is R_c + X. Its altitude is r - R_s, R_s the
surface radius ``orbit.surface`` (``[orbit] surface_radius``; by default the Earth's equatorial
radius for Earth's mu). Checked at every body and at the interior tether points s = 0.05, ..., 0.95
(the grid of the tension checks):

* at the stationkeeping equilibrium (:func:`require_above_surface`), with R_c the orbit radius, at
  perigee for an elliptic orbit: a system with a point below is refused (SystemDefinitionError naming
  the body or tether);
* along a simulation (:func:`first_below`, at R_c(t)), where ``simulate`` stops with status
  "below surface" at the first time a point reaches the surface, located by bisection.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tethercontrol.model.plant import Model
from tethercontrol.model.tether_templates import TENSION_POINTS
from tethercontrol.system.orbit import Orbit
from tethercontrol.system.validation import SystemDefinitionError

INTERIOR = np.linspace(0.0, 1.0, TENSION_POINTS)[1:-1]  # s of the tether points between the bodies


def point_labels(model: Model) -> list[str]:
    """The name of every checked point, in the column order of :func:`altitudes`: ``bodies[i]``, then
    ``tethers[j] at s = ...`` for every interior s (outer) and tether (inner)."""
    bodies = [f"bodies[{i}]" for i in range(1, model.system.n_bodies + 1)]
    return bodies + [f"tethers[{j}] at s = {s:.2f}" for s in INTERIOR for j in range(1, model.system.n_tethers + 1)]


def _positions(model: Model, which: str) -> ca.Function:
    """(q, t) -> 3 x points: the orbital-frame positions [m] of the bodies (``which`` = "bodies") or of
    every interior tether point ("interior"), expanded to SX (7x faster to evaluate on TECS, where it
    runs at every output time)."""

    def build() -> ca.Function:
        q, t = ca.MX.sym("q", model.n_q), ca.MX.sym("t")
        if which == "bodies":
            points = model.body_positions(q, t)
        else:
            points = ca.horzcat(*[model.tether_point(q, t, float(s)) for s in INTERIOR])
        return ca.Function(f"surface_{which}", [q, t], [points]).expand()

    return model.cached(("surface", which), build)


def centre_radius(orbit: Orbit, true_anomaly: np.ndarray) -> np.ndarray:
    """Orbit radius of the centre of mass r = a (1 - e^2) / (1 + e cos(nu)) [m] at true anomalies nu [rad]."""
    e = orbit.eccentricity
    return orbit.a * (1.0 - e * e) / (1.0 + e * np.cos(np.asarray(true_anomaly, float)))


def _altitudes_of(model: Model, which: str, t: np.ndarray, q: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Altitude r - R_s [m] of the ``which`` points (:func:`_positions`), samples x points."""
    count = len(t)
    points = np.array(_positions(model, which).map(count)(q.T, t[None, :])).reshape(3, count, -1)
    return _altitudes(model, points, radius)


def _altitudes(model: Model, points: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Altitude r - R_s [m] of ``points`` (3 x samples x points, orbital frame) at R_c = ``radius``."""
    x, y, z = points
    return np.sqrt((radius[:, None] + x) ** 2 + y**2 + z**2) - model.system.orbit.surface


def _radius(model: Model, t: np.ndarray) -> np.ndarray:
    """R_c [m] at the times t [s]: the orbit radius at the model's true anomaly."""
    return centre_radius(model.system.orbit, np.array(model.orbit.map(len(t))(t[None, :])[2]).ravel())


def altitudes(model: Model, t: np.ndarray, q: np.ndarray, radius: np.ndarray | None = None) -> np.ndarray:
    """Altitude r - R_s [m] of every body and interior tether point (module docstring), samples x
    points (:func:`point_labels`), at times ``t`` [s] (samples) and coordinates ``q`` (samples x n_q);
    ``radius`` [m] is R_c per sample, by default the orbit's at each time."""
    t, q = np.asarray(t, float), np.asarray(q, float)
    radius = _radius(model, t) if radius is None else np.asarray(radius, float)
    return np.hstack([_altitudes_of(model, which, t, q, radius) for which in ("bodies", "interior")])


def first_below(
    model: Model, t: np.ndarray, q: np.ndarray, known: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[int, str] | None:
    """(sample, name of the lowest point) of the first sample (times ``t`` [s], coordinates ``q``,
    samples x n_q) with a body or tether point below the surface, or None. The tether points are
    evaluated only where they could be below: altitude changes by at most the distance moved, so a point
    of tether j is at least min(h_j, h_j+1) - S_j / 2 high, S_j its arc length, taken as at most twice
    its unstretched length l_j (strain and transverse slopes far below 1). ``known``: the body positions
    (samples x 3 x bodies) [m] and unstretched lengths (samples x tethers) [m] where already evaluated."""
    t, q = np.asarray(t, float), np.asarray(q, float)
    radius = _radius(model, t)
    if known is None:
        bodies = _altitudes_of(model, "bodies", t, q, radius)
        lengths = np.array(model.lengths.map(len(t))(q.T, t[None, :])).T  # samples x tethers
    else:
        positions, lengths = known
        bodies = _altitudes(model, positions.transpose(1, 0, 2), radius)
    candidates = np.flatnonzero(_lowest_possible(bodies, lengths) < 0.0)
    if candidates.size == 0:
        return None
    heights = altitudes(model, t[candidates], q[candidates], radius[candidates])
    below = np.flatnonzero(heights.min(axis=1) < 0.0)
    if below.size == 0:
        return None
    return int(candidates[below[0]]), point_labels(model)[int(np.argmin(heights[below[0]]))]


def _lowest_possible(bodies: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """A lower bound [m] on the altitude of every body and tether point, per sample, from the body
    altitudes (samples x bodies) and unstretched lengths (samples x tethers) [m] (:func:`first_below`)."""
    reach = np.minimum(bodies[:, :-1], bodies[:, 1:]) - lengths
    return np.minimum(bodies.min(axis=1), reach.min(axis=1, initial=np.inf))


def require_above_surface(model: Model, q: np.ndarray, orbit: Orbit, where: str) -> None:
    """Refuse a configuration q (model order) with any point at or below the surface of ``orbit`` when
    the centre of mass is at its perigee (the lowest it goes); ``where`` says what q is, for the message.
    The tether points are evaluated only where the bodies leave them room to be below (the bound of
    :func:`first_below`): building their Function costs seconds on a long chain."""
    q = np.asarray(q, float)
    radius = np.array([orbit.perigee])
    bodies = _altitudes(model, np.array(model.body_positions(q, 0.0))[:, None, :], radius)
    if _lowest_possible(bodies, np.array(model.lengths(q, 0.0)).T)[0] > 0.0:
        return
    heights = altitudes(model, np.zeros(1), q[None, :], radius)[0]
    lowest = int(np.argmin(heights))
    if heights[lowest] > 0.0:
        return
    size_key = "orbit.radius" if orbit.is_circular else "orbit.semi_major_axis"
    perigee = "radius" if orbit.is_circular else "perigee radius"
    raise_by = -heights[lowest] / (1.0 - orbit.eccentricity)  # the perigee a (1 - e) must rise by -h
    raise SystemDefinitionError(
        point_labels(model)[lowest],
        f"at altitude {heights[lowest]:.6g} m, below the surface, {where} (orbit {perigee} {orbit.perigee:.9g} m, "
        f"surface: {orbit.surface_description}): raise {size_key} by more than {raise_by:.6g} m, or "
        "shorten the chain below the centre of mass",
    )
