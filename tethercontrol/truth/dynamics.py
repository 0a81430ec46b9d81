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

A segment is taut where e > 0 and e + c e' > 0: its *slack margin* min(e, e + c e') (``watched``, the
right-hand side's ``zero`` output, one per segment) is what the integrators watch between outputs
for slack phases too short to be seen at them (``explicit.py``, ``integration.py``).

Perturbed chains (``air_points`` = M > 0; the inertial frame only, w = 0) append to p the
perturbation parameters [C_J2 = mu J2 R^2, the pole k (3), the air's rate w_a, the density table's M
radii r_i (increasing) and M values ln rho_i, the drag factors C_D A / 2 of the nodes, the drag
factors C_D d / 2 of the segments] and add to every node the J2 acceleration
- (3 C_J2 / (2 r^5)) ((1 - 5 (r.k)^2 / r^2) r + 2 (r.k) k) (minus the gradient of the potential
C_J2 (3 (r.k)^2 / r^2 - 1) / (2 r^3) per unit mass, which ``energy`` then includes) and the drag
- rho |v_r| v_r C_D A / 2 of the air (ln rho piecewise linear in |r| through the table, extrapolated
beyond its ends; the air moving at w_a k x r). A segment feels the cross-flow drag
- rho |v_n| v_n |d| C_D d / 2 at its midpoint (v_n the midpoint's air-relative velocity normal to d),
half on each end node.
"""

from __future__ import annotations

import functools

import casadi as ca

FIXED_PARAMETERS = 6  # mu, c, w, o
PERTURBATION_PARAMETERS = 5  # C_J2, k (3), w_a; then the density table and the drag factors


def parameter_count(n_nodes: int, air_points: int = 0) -> int:
    count = FIXED_PARAMETERS + n_nodes + 2 * (n_nodes - 1)
    return count + PERTURBATION_PARAMETERS + 2 * air_points + 2 * n_nodes - 1 if air_points else count


class ChainSymbols:
    """SX symbols and the shared sub-expressions of a chain of ``n_nodes`` nodes (``air_points`` > 0:
    perturbed, with a density table of that many points, module docstring)."""

    def __init__(self, n_nodes: int, air_points: int = 0):
        n, s = n_nodes, n_nodes - 1
        self.n_nodes = n
        self.perturbed = air_points > 0
        self.t = ca.SX.sym("t")
        self.x = ca.SX.sym("x", 6 * n)
        self.p = ca.SX.sym("p", parameter_count(n, air_points))
        self.mu, self.c, self.w, origin = self.p[0], self.p[1], self.p[2], self.p[3:6]
        self.masses = self.p[FIXED_PARAMETERS : FIXED_PARAMETERS + n].T
        self.stiffness = self.p[FIXED_PARAMETERS + n : FIXED_PARAMETERS + n + s].T
        base = FIXED_PARAMETERS + n + 2 * s
        self.rest = self.p[FIXED_PARAMETERS + n + s : base].T
        if self.perturbed:
            self.j2, self.pole, self.air_rate = self.p[base], self.p[base + 1 : base + 4], self.p[base + 4]
            table = base + PERTURBATION_PARAMETERS
            self.air_radii = self.p[table : table + air_points]
            self.air_logs = self.p[table + air_points : table + 2 * air_points]
            drag = table + 2 * air_points
            self.node_drag = self.p[drag : drag + n].T
            self.segment_drag = self.p[drag + n :].T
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
        self.watched = ca.fmin(self.strain, self.strain + self.c * strain_rate)  # slack where <= 0
        self.absolute = self.r + ca.repmat(origin, 1, n)  # from the Earth's centre
        self.radius = ca.sqrt(ca.sum1(self.absolute * self.absolute))

    def acceleration(self, applied: ca.SX | None = None) -> ca.SX:
        """3 x nodes: the node accelerations relative to the frame [m/s^2], with the forces
        ``applied`` to the nodes (3 x nodes [N], e.g. a distributed load's) if given."""
        return self.acceleration_from(self.forces(applied))

    def forces(self, applied: ca.SX | None = None) -> ca.SX:
        """3 x nodes [N]: the segments' pulls, the drag where perturbed and ``applied``."""
        pull = ca.repmat(self.tension / self.length, 3, 1) * self.d  # on the lower node of each segment
        zero = ca.SX.zeros(3, 1)
        force = ca.horzcat(pull, zero) - ca.horzcat(zero, pull)
        if applied is not None:
            force += applied
        if self.perturbed:
            force += self.drag_force()
        return force

    def acceleration_from(self, force: ca.SX) -> ca.SX:
        """3 x nodes [m/s^2]: ``force`` (3 x nodes [N]) over the node masses, with gravity (and J2)
        and, for w != 0, the frame's terms."""
        axis = ca.vertcat(0.0, 0.0, self.w)
        frame = ca.SX.zeros(3, self.n_nodes)
        for k in range(self.n_nodes):
            frame[:, k] = -2.0 * ca.cross(axis, self.v[:, k]) - ca.cross(axis, ca.cross(axis, self.absolute[:, k]))
        return force / ca.repmat(self.masses, 3, 1) + self.gravity() + frame

    def inertial_velocity(self) -> ca.SX:
        """3 x nodes [m/s]: the node velocities in a non-rotating frame, v + w z x (o + r) (v itself
        where the frame does not turn)."""
        spin = ca.vertcat(-self.w * self.absolute[1, :], self.w * self.absolute[0, :], ca.SX.zeros(1, self.n_nodes))
        return self.v + spin

    def gravity(self) -> ca.SX:
        """3 x nodes [m/s^2]: the inverse-square gravity at every node, and J2 where perturbed."""
        gravity = -ca.repmat(self.mu / self.radius**3, 3, 1) * self.absolute
        return gravity + self.j2_acceleration() if self.perturbed else gravity

    def _along_pole(self, r: ca.SX) -> ca.SX:
        return ca.mtimes(self.pole.T, r)  # 1 x columns: r . k

    def j2_acceleration(self) -> ca.SX:
        """3 x nodes [m/s^2]: minus the gradient of the J2 potential (module docstring)."""
        radius, along = self.radius, self._along_pole(self.absolute)
        radial = 1.0 - 5.0 * along**2 / radius**2
        factor = -1.5 * self.j2 / radius**5
        return ca.repmat(factor * radial, 3, 1) * self.absolute + ca.repmat(factor * 2.0 * along, 3, 1) * ca.repmat(
            self.pole, 1, self.n_nodes
        )

    def _air_relative(self, r: ca.SX, v: ca.SX) -> tuple[ca.SX, ca.SX]:
        """(rho [kg/m^3], v_r [m/s]) at absolute positions r with velocities v (3 x columns)."""
        radius = ca.sqrt(ca.sum1(r * r))
        rho = ca.exp(ca.horzcat(*[ca.pw_lin(radius[k], self.air_radii, self.air_logs) for k in range(r.shape[1])]))
        air = ca.SX.zeros(r.shape)
        for k in range(r.shape[1]):
            air[:, k] = self.air_rate * ca.cross(self.pole, r[:, k])
        return rho, v - air

    def drag_force(self) -> ca.SX:
        """3 x nodes [N]: the drag of the nodes and the cross-flow drag of the segments."""
        rho, relative = self._air_relative(self.absolute, self.v)
        speed = ca.sqrt(ca.sum1(relative * relative))
        force = -ca.repmat(self.node_drag * rho * speed, 3, 1) * relative
        middle = 0.5 * (self.absolute[:, 1:] + self.absolute[:, :-1])
        rho_m, relative_m = self._air_relative(middle, 0.5 * (self.v[:, 1:] + self.v[:, :-1]))
        unit = self.d / ca.repmat(self.length, 3, 1)
        normal = relative_m - ca.repmat(ca.sum1(relative_m * unit), 3, 1) * unit
        normal_speed = ca.sqrt(ca.sum1(normal * normal))
        half = -0.5 * ca.repmat(self.segment_drag * rho_m * normal_speed * self.length, 3, 1) * normal
        zero = ca.SX.zeros(3, 1)
        return force + ca.horzcat(half, zero) + ca.horzcat(zero, half)

    def energy(self) -> ca.SX:
        """Kinetic (velocities relative to the frame) + gravitational + strain energy [J]."""
        kinetic = 0.5 * ca.sum2(self.masses * ca.sum1(self.v * self.v))
        gravity = -ca.sum2(self.mu * self.masses / self.radius)
        strain = 0.5 * ca.sum2(self.stiffness * self.rest * ca.fmax(self.strain, 0.0) ** 2)
        if self.perturbed:
            along = self._along_pole(self.absolute)
            gravity += ca.sum2(self.masses * self.j2 * (3.0 * along**2 / self.radius**2 - 1.0) / (2.0 * self.radius**3))
        return kinetic + gravity + strain


@functools.cache
def chain_functions(n_nodes: int, air_points: int = 0) -> dict[str, ca.Function]:
    """The SX Functions of a chain of ``n_nodes`` nodes (module docstring; ``air_points`` > 0: with J2
    and drag through a density table of that many points), built once per count:
    ``ode(t, x, z, p, u) -> ([v; a], alg, quad, zero)`` (CasADi's integrator form; z, u and the
    other outputs empty), ``tension(x, p)`` -> segment tensions [N]
    (1 x segments), ``energy(x, p)`` [J], ``gravity(x, p)`` -> the gravity (and J2) at every node
    [m/s^2] (3 x nodes)."""
    sym = ChainSymbols(n_nodes, air_points)
    return {
        "ode": ode_function("tc_beads", sym, sym.acceleration()),
        "gravity": ca.Function("bead_gravity", [sym.x, sym.p], [sym.gravity()], ["x", "p"], ["gravity"]),
        "tension": ca.Function("bead_tension", [sym.x, sym.p], [sym.tension], ["x", "p"], ["tension"]),
        "energy": ca.Function("bead_energy", [sym.x, sym.p], [sym.energy()], ["x", "p"], ["energy"]),
    }


def ode_function(name: str, sym: ChainSymbols, acceleration: ca.SX, extra: ca.SX | None = None) -> ca.Function:
    """``name(t, x, z, p, u) -> ([v; a], alg, quad, zero)`` (CasADi's integrator form; z, u, alg and
    quad empty) for the node accelerations ``acceleration`` (3 x nodes) of ``sym``'s chain, ``zero``
    every segment's slack margin (``sym.watched``: module docstring); ``extra``: more parameters
    appended to p."""
    empty = ca.SX(0, 1)
    derivative = ca.vertcat(sym.x[3 * sym.n_nodes :], ca.vec(acceleration))
    p = sym.p if extra is None else ca.vertcat(sym.p, extra)
    return ca.Function(
        name,
        [sym.t, sym.x, empty, p, empty],
        [derivative, empty, empty, ca.vec(sym.watched)],
        ["t", "x", "z", "p", "u"],
        ["ode", "alg", "quad", "zero"],
    )


def thrust_forces(sym: ChainSymbols, body_nodes: tuple[int, ...], thrust: ca.SX, masses: ca.SX | None = None) -> ca.SX:
    """3 x nodes [N, inertial]: each body's orbital-frame ``thrust`` (3 per body, x radial, y along
    track, z orbit normal) on its node, the frame that of the nodes' centre of mass (weighted by
    ``masses``, default the chain's)."""
    n_nodes = sym.n_nodes
    masses = sym.masses if masses is None else masses
    total = ca.sum2(masses)
    position = ca.sum2(sym.absolute * ca.repmat(masses, 3, 1)) / total
    velocity = ca.sum2(sym.inertial_velocity() * ca.repmat(masses, 3, 1)) / total  # the orbit's, in a turning frame too
    x_axis = position / ca.norm_2(position)
    normal = ca.cross(position, velocity)
    z_axis = normal / ca.norm_2(normal)
    y_axis = ca.cross(z_axis, x_axis)
    applied = ca.SX.zeros(3, n_nodes)
    for b, node in enumerate(body_nodes):
        applied[:, node] = x_axis * thrust[3 * b] + y_axis * thrust[3 * b + 1] + z_axis * thrust[3 * b + 2]
    return applied
