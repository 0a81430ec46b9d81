"""The model a kinematic OCP integrates (:class:`OcpModel`): the system with every tether length a
coordinate (``system.variants.ocp_system``; rigid and undamped by default, or its own modes and
damping), one coordinate driven by the control, the others following M q'' = f; its tensions and
crawler drive forces as outputs. ``replay_damping`` is the damping ``tc.simulate`` uses when a
planned profile is replayed, so that the OCP and the replay agree.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import casadi as ca

from tethercontrol.analysis.equilibrium import equilibrium
from tethercontrol.analysis.linear import damping_coefficient
from tethercontrol.model.compiled import compiled
from tethercontrol.model.plant import Model
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.variants import ocp_system, reference_system

REDUCED_TOLERANCE = 1e-10  # CVODES rtol = atol of the reduced model


FLEXIBLE_TOLERANCE = 1e-10  # the flexible dumbbell's adjoint gradient then matches central differences to 1e-7


def replay_damping(system: TetheredSystem, moved: Sequence[int]) -> float:
    """The damping coefficient c [s] of Eq. (21) that ``tc.simulate`` uses when it replays a profile
    of the tethers ``moved`` in ``system`` (its stationkeeping model, those tethers at fixed length)."""
    if system.structural_damping_ratio == 0.0:
        return 0.0
    tethers = list(system.tethers)
    for tether in moved:
        tethers[tether - 1] = dataclasses.replace(tethers[tether - 1], length_control="fixed", profile=None)
    # no sensors: a reel sensor of a tether now fixed would not be one the system offers
    reference = Model(reference_system(dataclasses.replace(system, tethers=tuple(tethers), sensors=())))
    return damping_coefficient(reference, equilibrium(reference))


class OcpModel:
    """The OCP's model (:func:`ocp_system`) with one kinematic control a: x = [q; v], x' = [v; w],
    where w = q'' solves A w = b: the rows of M w = f of the non-length coordinates and, in the
    length rows, w_l = the imposed l'' (``motion[j] * a`` for the tethers j that ``motion`` names: a
    deployed tether {j: 1}, a crawler {j: 1, j + 1: -1}; 0 for the others); its tensions, and the drive
    force of each body in ``crawlers``.

    Reduced model: the right-hand side with w from a symbolic solve of the small non-length block
    (plain SX, interpreted). Flexible model: a numeric QR solve inside the right-hand side, compiled
    with its Jacobian and reverse derivative (a symbolic solve of 18 coordinates is too large).
    """

    def __init__(
        self,
        system: TetheredSystem,
        motion: Mapping[int, float],
        flexible: bool = False,
        crawlers: Sequence[int] = (),
    ):
        self.system, self.flexible = ocp_system(system, flexible), flexible
        self.model = model = Model(self.system)
        self.n, self.n_reel = model.n_q, len(model.tension_tethers)
        self.length_index = lengths = [model.coordinates.tethers[j - 1].length for j in model.tension_tethers]
        self.motion = {model.tension_tethers.index(j): sign for j, sign in motion.items()}
        self.equilibrium = equilibrium(model)
        self.angles = [i for i, name in enumerate(model.coordinate_names) if name.split("_")[0] in ("theta", "phi")]
        damping = replay_damping(system, tuple(motion)) if flexible else 0.0
        x, w, a, t = ca.SX.sym("x", 2 * self.n), ca.SX.sym("w", self.n), ca.SX.sym("a"), ca.SX.sym("t")
        q, v = x[: self.n], x[self.n :]
        mass = model.mass_matrix(q, t)
        forces = model.forces(q, v, ca.DM.zeros(model.n_u), t, damping)
        imposed = ca.SX.zeros(self.n_reel)
        for row, sign in self.motion.items():
            imposed[row] = sign * a
        # The force each length row needs, its reel force [N]; a crawler's drive along +s (towards the
        # body above) is the difference of the reel forces of its tethers above and below.
        reel = forces[lengths] - ca.mtimes(mass[lengths, :], w)
        index = model.tension_tethers.index
        drives = [reel[index(body)] - reel[index(body - 1)] for body in crawlers]
        self.drive_names = tuple(f"drive_{body}" for body in crawlers)
        if flexible:  # the tension from the strain at both ends of every tether
            self.tension_names = tuple(
                f"tension_{j}_{end}" for end in ("lower", "upper") for j in range(1, self.system.n_tethers + 1)
            )
            tensions = ca.vec(model.tension(q, t)[:, [0, -1]])
        else:  # a rigid tether has no strain: the reel force where it leaves its deployer
            self.tension_names = tuple(f"tension_{j}_{self.system.tethers[j - 1].deployer}" for j in model.tension_tethers)
            tensions = reel
        kind = ca.MX if flexible else ca.SX
        xk, ak, tk = kind.sym("x", 2 * self.n), kind.sym("a"), kind.sym("t")
        if flexible:  # numeric QR solve of A w = b (a symbolic solve of 18 coordinates is too large)
            residual = ca.mtimes(mass, w) - forces
            residual[lengths] = w[lengths] - imposed
            matrix, rhs = ca.Function(
                "linear", [x, a, t], [ca.jacobian(residual, w), -ca.substitute(residual, w, ca.DM.zeros(self.n))]
            )(xk, ak, tk)
            accelerations = ca.Function("accelerations", [xk, ak, tk], [ca.solve(matrix, rhs, "qr")])
        else:  # symbolic solve of the small non-length block
            rest = [i for i in range(self.n) if i not in lengths]
            accel = ca.SX.zeros(self.n)
            accel[lengths] = imposed
            accel[rest] = ca.solve(mass[rest, rest], forces[rest] - ca.mtimes(mass[rest, lengths], imposed))
            accelerations = ca.Function("accelerations", [x, a, t], [accel])
        # Outputs: the tensions (the floor holds them), then the crawlers' drive forces.
        outputs_of_w = ca.Function("outputs_of_w", [x, w, t], [ca.vertcat(tensions, *drives)])
        self.outputs = ca.Function("outputs", [xk, ak, tk], [outputs_of_w(xk, accelerations(xk, ak, tk), tk)])
        # The ODE in normalised time tau in [0, 1] over a stretch of duration h from t0, p = (a, h, t0).
        tau, p, empty = kind.sym("tau"), kind.sym("p", 3), kind(0, 1)
        velocity = p[1] * ca.vertcat(xk[self.n :], accelerations(xk, p[0], p[2] + tau * p[1]))
        ode = ca.Function("tc_ocp_ode", [tau, xk, empty, p, empty], [velocity, empty, empty, empty], ["t", "x", "z", "p", "u"], ["ode", "alg", "quad", "zero"])  # fmt: skip
        # Its code holds this system's numbers (the model's parameters enter as constants), so they are
        # part of the library's key.
        key = (model.structure, tuple(model.p), damping, tuple(sorted(motion.items())), tuple(crawlers))
        self.rhs = compiled(ode.name(), key, lambda: ode, ("jacobian", "reverse")) if flexible else ode

    def flow(self, samples: int, tolerance: float) -> ca.Function:
        """One control interval in normalised time, parameters (a, h, t0): the state at
        tau = 1/samples, ..., 1."""
        grid = [i / samples for i in range(1, samples + 1)]
        return ca.integrator("interval", "cvodes", self.rhs, 0.0, grid, {"abstol": tolerance, "reltol": tolerance})
