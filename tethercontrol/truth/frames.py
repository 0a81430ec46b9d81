"""Frames of the bead model: the inertial (Earth-centred, perifocal) frame, the orbital frame of the
centre of mass, and the libration angles and stretches of the tethers' chords in it.

Inertial frame: origin at the Earth's centre, x towards the perigee of the system's orbit (its
position at true anomaly 0), z along the orbit normal, y = z x x.

Orbital frame of the centre of mass (docs/conventions.md), from the centre of mass's inertial
position R_c and velocity V_c (mass-weighted means of the nodes'): X along R_c, Z along the
osculating orbit normal h = R_c x V_c, Y = Z x X; it rotates at |h| / |R_c|^2 about Z (the slow turn
of the osculating plane itself, from the gravity-gradient force on the centre of mass, O((l/R)^2), is
not part of the rates).

Librations and stretch of tether j, from the chord d = r_{body j+1} - r_{body j} in the orbital frame,
by the design model's definitions: d = |d| (cos phi cos theta, cos phi sin theta, sin phi), stretch =
|d| - l_j. In the assumed-mode model the chord is exactly (l_j + sum_k xi_j_k) e1 (X_k(1) = 1,
Y_k(1) = Z_k(1) = 0), so theta_j, phi_j are the chord's angles and sum_k xi_j_k = |d| - l_j there too.
"""

from __future__ import annotations

import math

import numpy as np

from tethercontrol.system.orbit import Orbit


def orbit_state(orbit: Orbit) -> tuple[np.ndarray, np.ndarray]:
    """The Keplerian position [m] and velocity [m/s] (inertial frame) at t = 0: true anomaly
    ``orbit.true_anomaly`` on the orbit of semi-major axis a and eccentricity e."""
    a, e, nu, mu = orbit.a, orbit.eccentricity, orbit.true_anomaly, orbit.mu
    semi_latus = a * (1.0 - e * e)
    radius = semi_latus / (1.0 + e * math.cos(nu))
    position = radius * np.array([math.cos(nu), math.sin(nu), 0.0])
    velocity = math.sqrt(mu / semi_latus) * np.array([-math.sin(nu), e + math.cos(nu), 0.0])
    return position, velocity


def orbital_frame(position: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, float]:
    """(C, rate) for centre-of-mass states (..., 3): C (..., 3, 3) has the orbital frame's X, Y, Z
    axes as columns (inertial components), rate = |h| / |R|^2 [rad/s] about Z (module docstring)."""
    h = np.cross(position, velocity)
    x = position / np.linalg.norm(position, axis=-1, keepdims=True)
    z = h / np.linalg.norm(h, axis=-1, keepdims=True)
    y = np.cross(z, x)
    rate = np.linalg.norm(h, axis=-1) / np.sum(position * position, axis=-1)
    return np.stack([x, y, z], axis=-1), rate


def centre_of_mass(masses: np.ndarray, r: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mass-weighted mean position and velocity of nodes r, v (..., nodes, 3)."""
    weights = masses / masses.sum()
    return np.einsum("n,...nk->...k", weights, r), np.einsum("n,...nk->...k", weights, v)


def to_inertial(
    masses: np.ndarray, rho: np.ndarray, rho_dot: np.ndarray, position: np.ndarray, velocity: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Inertial node states (nodes, 3) from orbital-frame positions ``rho`` [m] and velocities
    relative to the rotating frame ``rho_dot`` [m/s], placed so that the nodes' centre of mass has the
    inertial ``position`` and ``velocity``: the nodes' own centre-of-mass offset (and its rate) is
    removed first, so the orbit is that of the chain's centre of mass, whatever its discretisation."""
    offset, offset_rate = centre_of_mass(masses, rho, rho_dot)
    rho, rho_dot = rho - offset, rho_dot - offset_rate
    frame, rate = orbital_frame(position, velocity)
    placed = rho @ frame.T
    spin = rate * frame[:, 2]
    return position + placed, velocity + np.cross(spin, placed) + rho_dot @ frame.T


def chord_coordinates(masses: np.ndarray, body_nodes: np.ndarray, r: np.ndarray, v: np.ndarray):
    """Libration angles, their rates and chord lengths of every tether from inertial node states
    r, v (samples, nodes, 3): (theta, phi, theta_dot, phi_dot, chord), each (samples, tethers), in rad,
    rad/s and m (module docstring; theta unwrapped along the samples)."""
    position, velocity = centre_of_mass(masses, r, v)
    frame, rate = orbital_frame(position, velocity)
    d = r[:, body_nodes[1:]] - r[:, body_nodes[:-1]]  # samples x tethers x 3, inertial
    d_dot = v[:, body_nodes[1:]] - v[:, body_nodes[:-1]]
    spin = rate[:, None] * frame[:, :, 2]  # samples x 3
    d_dot = d_dot - np.cross(spin[:, None, :], d)
    d, d_dot = np.einsum("sik,stk->sti", np.swapaxes(frame, 1, 2), d), np.einsum("sik,stk->sti", np.swapaxes(frame, 1, 2), d_dot)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    xd, yd, zd = d_dot[..., 0], d_dot[..., 1], d_dot[..., 2]
    planar = np.hypot(x, y)
    chord = np.sqrt(planar**2 + z**2)
    theta = np.unwrap(np.arctan2(y, x), axis=0)
    phi = np.arctan2(z, planar)
    theta_dot = (x * yd - y * xd) / planar**2
    planar_dot = (x * xd + y * yd) / planar
    phi_dot = (zd * planar - z * planar_dot) / chord**2
    return theta, phi, theta_dot, phi_dot, chord
