"""The Coriolis tilt of a chain whose inertia changes (a crawler's transfer, a deployment).

A rigid body in a circular orbit whose in-plane inertia I about its centre of mass changes keeps
d/dt [I (Omega + theta')] = -3 Omega^2 I sin(theta) cos(theta) about the orbit normal; when I changes
slowly against the libration period, theta' and theta'' are small and the balance of the Coriolis
term I' Omega with the gravity-gradient restoring term gives the quasi-static tilt

    theta_qs = -I' / (3 Omega I)   [rad, towards +Y_c; an outward motion (I' > 0) lags behind].

:func:`chain_tilt` measures the tilt of a simulated chain of point bodies: the angle of the in-plane
principal axis of its bodies from the local vertical, and its inertia I = sum m (x^2 + y^2) about the
orbit normal (orbital frame, origin at the centre of mass; the tethers' mass is left out).
"""

from __future__ import annotations

import numpy as np

from tethercontrol.model.plant import Model
from tethercontrol.sim.result import SimulationResult


def chain_tilt(result: SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    """The chain's in-plane tilt [rad] and inertia [kg m^2] at every output time of ``result``.

    The tilt is the angle from X_c (the local vertical) to the principal axis of the bodies' in-plane
    distribution, 0.5 atan2(2 sum m x y, sum m (x^2 - y^2)), positive towards +Y_c.
    """
    model = Model(result.system)
    masses = np.array([b.mass for b in result.system.bodies])
    positions = model.body_positions.map(len(result.t))
    xyz = np.array(positions(result.q.T, result.t)).reshape(3, len(masses), len(result.t), order="F")
    x, y = xyz[0], xyz[1]
    product = (masses[:, None] * x * y).sum(axis=0)
    spread = (masses[:, None] * (x**2 - y**2)).sum(axis=0)
    inertia = (masses[:, None] * (x**2 + y**2)).sum(axis=0)
    return 0.5 * np.arctan2(2.0 * product, spread), inertia


def quasi_static_tilt(t: np.ndarray, inertia: np.ndarray, mean_motion: float) -> np.ndarray:
    """theta_qs = -I' / (3 Omega I) [rad] (module docstring), with I' by central differences of
    ``inertia`` [kg m^2] at times ``t`` [s]; ``mean_motion`` Omega [rad/s]."""
    return -np.gradient(inertia, t) / (3.0 * mean_motion * inertia)
