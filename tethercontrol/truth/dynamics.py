"""Equations of motion of a bead chain (CasADi SX): exact inverse-square gravity, tension-only
Kelvin-Voigt segments, in an Earth-centred frame that rotates at a constant rate w about its z axis
(w = 0: inertial).

State x = [r; v] [m, m/s]: r = (x_1, y_1, z_1, x_2, ...) the node positions in that frame relative to
a fixed point o of it (node-major; o = 0 for the simulation, the equilibrium's centre of mass for the
equilibrium, where node offsets of a few km keep full precision in the spring forces), v their
velocities relative to the frame. Parameters p = [mu, c, w, o (3), masses (nodes), EA (segments), L0
(segments)]: mu [m^3/s^2], c the Rayleigh coefficient [s] (docs/model.md, Eq. 21), w [rad/s], o [m],
node masses [kg], axial stiffness EA [N] and unstretched length L0 [m] of every segment. The Functions
depend on the node count only, so one compiled library serves every system with as many nodes.

Segment m joins nodes m and m + 1: d = r_{m+1} - r_m, strain e = |d| / L0 - 1, strain rate
e' = d . d' / (|d| L0), tension T = EA (e + c e') where e > 0 and that is positive, else 0 (a slack
segment, e <= 0, carries nothing, and a tether cannot push). Node m feels + T d / |d|, node m + 1
- T d / |d|. The strain energy is EA L0 max(e, 0)^2 / 2 (C^1 in r: the force is continuous at the
slack limit, its derivative jumps). Each node also feels - mu m r / |r|^3 and, for w != 0, the
Coriolis and centrifugal forces - 2 m w x v - m w x (w x r).
"""

from __future__ import annotations

import functools

import casadi as ca

FIXED_PARAMETERS = 6  # mu, c, w, o


def parameter_count(n_nodes: int) -> int:
    return FIXED_PARAMETERS + n_nodes + 2 * (n_nodes - 1)


class ChainSymbols:
    """SX symbols and the shared sub-expressions of a chain of ``n_nodes`` nodes."""

    def __init__(self, n_nodes: int):
        n, s = n_nodes, n_nodes - 1
        self.n_nodes = n
        self.x = ca.SX.sym("x", 6 * n)
        self.p = ca.SX.sym("p", parameter_count(n))
        self.mu, self.c, self.w, origin = self.p[0], self.p[1], self.p[2], self.p[3:6]
        self.masses = self.p[FIXED_PARAMETERS : FIXED_PARAMETERS + n].T
        self.stiffness = self.p[FIXED_PARAMETERS + n : FIXED_PARAMETERS + n + s].T
        self.rest = self.p[FIXED_PARAMETERS + n + s :].T
        self.r = ca.reshape(self.x[: 3 * n], 3, n)
        self.v = ca.reshape(self.x[3 * n :], 3, n)
        self.d = self.r[:, 1:] - self.r[:, :-1]
        d_dot = self.v[:, 1:] - self.v[:, :-1]
        self.length = ca.sqrt(ca.sum1(self.d * self.d))
        self.strain = self.length / self.rest - 1.0
        strain_rate = ca.sum1(self.d * d_dot) / (self.length * self.rest)
        pull = self.stiffness * (self.strain + self.c * strain_rate)
        taut = ca.logic_and(self.strain > 0.0, pull > 0.0)
        self.tension = ca.if_else(taut, pull, 0.0)
        self.absolute = self.r + ca.repmat(origin, 1, n)  # from the Earth's centre
        self.radius = ca.sqrt(ca.sum1(self.absolute * self.absolute))

    def acceleration(self) -> ca.SX:
        """3 x nodes: the node accelerations relative to the frame [m/s^2]."""
        pull = ca.repmat(self.tension / self.length, 3, 1) * self.d  # on the lower node of each segment
        zero = ca.SX.zeros(3, 1)
        force = ca.horzcat(pull, zero) - ca.horzcat(zero, pull)
        gravity = -ca.repmat(self.mu / self.radius**3, 3, 1) * self.absolute
        axis = ca.vertcat(0.0, 0.0, self.w)
        frame = ca.SX.zeros(3, self.n_nodes)
        for k in range(self.n_nodes):
            frame[:, k] = -2.0 * ca.cross(axis, self.v[:, k]) - ca.cross(axis, ca.cross(axis, self.absolute[:, k]))
        return force / ca.repmat(self.masses, 3, 1) + gravity + frame

    def energy(self) -> ca.SX:
        """Kinetic (velocities relative to the frame) + gravitational + strain energy [J]."""
        kinetic = 0.5 * ca.sum2(self.masses * ca.sum1(self.v * self.v))
        gravity = -ca.sum2(self.mu * self.masses / self.radius)
        strain = 0.5 * ca.sum2(self.stiffness * self.rest * ca.fmax(self.strain, 0.0) ** 2)
        return kinetic + gravity + strain


@functools.cache
def chain_functions(n_nodes: int) -> dict[str, ca.Function]:
    """The SX Functions of a chain of ``n_nodes`` nodes (module docstring), built once per count:
    ``ode(t, x, z, p, u) -> ([v; a], alg, quad, zero)`` (CasADi's integrator form; z, u and the
    other outputs empty), ``tension(x, p)`` -> segment tensions [N]
    (1 x segments), ``energy(x, p)`` [J]."""
    sym = ChainSymbols(n_nodes)
    t, empty = ca.SX.sym("t"), ca.SX(0, 1)
    derivative = ca.vertcat(sym.x[3 * n_nodes :], ca.vec(sym.acceleration()))
    return {
        "ode": ca.Function(
            "tc_beads",
            [t, sym.x, empty, sym.p, empty],
            [derivative, empty, empty, empty],
            ["t", "x", "z", "p", "u"],
            ["ode", "alg", "quad", "zero"],
        ),  # fmt: skip
        "tension": ca.Function("bead_tension", [sym.x, sym.p], [sym.tension], ["x", "p"], ["tension"]),
        "energy": ca.Function("bead_energy", [sym.x, sym.p], [sym.energy()], ["x", "p"], ["energy"]),
    }
