"""The nonlinear equations of motion, Eq. (26): M(q, t) q'' = f(q, q', u, t), as CasADi Functions.

Frames and conventions follow docs/conventions.md: the orbital frame (X_c local vertical up, Y_c
along-track, Z_c orbit normal) rotates at the orbital rate Omega_c(t) about Z_c, with its origin at the
centre of mass of bodies plus tethers. The derivation is docs/model.md; the assembly from per-tether
templates is ``assembly.py`` and ``tether_templates.py``.

Parameters are data: every number of the system is an entry of the parameter vector p
(``parameters.py``: names such as ``bodies[3].mass``, ``tethers[2].axial_stiffness``,
``orbit.radius``), an input of every CasADi Function. Only the structure decides the Functions, which
are built once per structure and process and shared by every model of that structure, so a parameter
study builds and compiles nothing new (``compiled.py`` keys its libraries the same way).

A :class:`Model` binds its system's p: ``model.mass_matrix(q, t)`` evaluates M at the model's own
numbers, with numeric or CasADi arguments; ``model.functions.mass_matrix(q, t, p)`` is the Function
with p as its last input (for code generation and parameter studies).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.model import numeric
from tethercontrol.model.assembly import Assembly
from tethercontrol.model.coordinates import Coordinates
from tethercontrol.model.structured_jacobians import densified
from tethercontrol.model.tether_templates import TENSION_POINTS
from tethercontrol.renamed import renamed
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.inputs import input_names, tension_tethers
from tethercontrol.system.parameters import Structure, parameter_table, structure_of

__all__ = ["TENSION_POINTS", "Model", "ModelFunctions", "model_of"]


class ModelFunctions:
    """The CasADi Functions of one structure, each with the parameter vector p as its last input
    (all frames orbital, SI units; ``c`` [s] is the Rayleigh coefficient of Eq. 21, 0 = undamped):

    * ``residual(q, qdot, qddot, u, t, c, p)`` -> R = M q'' - f
    * ``mass_matrix(q, t, p)`` -> M; ``forces(q, qdot, u, t, c, p)`` -> f
    * ``state_derivative(x, u, t, c, p)`` -> [qdot; M^-1 f], x = [q; qdot]
    * ``residual_jacobians(q, qdot, qddot, u, t, c, p)`` -> (dR/dq, dR/dqdot, dR/du, M): the exact
      pieces of Eq. (30) (at rest on a circular orbit, K = -dR/dq, C = -dR/dqdot, B = -dR/du: Eq. 31)
    * ``static(q, u, p)`` -> (f, K, B) at rest: the stationkeeping equations and their Jacobians
    * ``parameter_jacobian(q, qdot, qddot, u, t, c, p)`` -> dR/dp
    * ``hamiltonian(q, qdot, t, p)`` -> qdot . dL/dqdot - L [J] (the Jacobi integral on a circular
      orbit); ``energies(q, qdot, t, p)`` -> (T, U_g, U_e) [J]; ``dissipation(q, qdot, t, p)`` -> D/c
    * ``body_positions(q, t, p)``, ``body_velocities(q, qdot, t, p)`` -> 3 x N (velocity relative to
      the rotating orbital frame); ``tether_point(q, t, s, p)`` -> 3 x (N-1), the point at s = x/l
    * ``tension(q, t, p)`` -> (N-1) x 21, EA (u' + (v'^2 + w'^2)/2) at s = 0, 0.05, ..., 1 [N] (the
      strain tension: zero for a rigid tether); ``tether_tension(q, qdot, qddot, u, t, c, p)`` -> the
      same with a rigid tether's constraint force instead (``rigid_tension.py``)
    * ``crawler_drive(q, qdot, qddot, u, t, c, p)`` -> the drive force [N] of every crawler along its
      tether: a driven one's input, the force a prescribed one's law needs (``crawlers.py``)
    * ``lengths(q, t, p)`` -> unstretched lengths [m]; ``masses(q, t, p)`` -> body masses [kg] (Eq. 1)
    * ``orbit(t, p)`` -> (rate [rad/s], alpha_0 [1/s^2], true anomaly [rad]); ``stretches(q)`` [m]

    Each is built on first use. :meth:`expanded` gives the SX form of one, for callers that evaluate
    the model on SX symbols (it grows with the number of tethers; MX forms do not).
    """

    def __init__(self, structure: Structure, parameter_names: tuple[str, ...]):
        self.structure = structure
        self.parameter_names = parameter_names
        if structure.driven_crawlers:  # one coordinate per crawler over the structure of free lengths
            from tethercontrol.model.crawler_reduction import ReducedAssembly, full_structure

            self.assembly = ReducedAssembly(structure, model_functions(full_structure(structure), parameter_names))
        else:
            self.assembly = Assembly(structure, parameter_names)
        self._expanded: dict[str, ca.Function] = {}
        self._derived: dict[Hashable, Any] = {}

    def _function(self, name: str, inputs: list[str], outputs: list[ca.MX], output_names: list[str]) -> ca.Function:
        sym = self.assembly.symbols
        return ca.Function(name, [sym[k] for k in inputs], outputs, [_INPUT_NAMES[k] for k in inputs], output_names)

    @functools.cached_property
    def residual(self) -> ca.Function:
        return self._function("residual", ["q", "v", "a", "u", "t", "c", "p"], [self.assembly.residual], ["R"])

    @functools.cached_property
    def residual_jacobians(self) -> ca.Function:
        structured = self.assembly.jacobians
        jacobians = [structured[k] for k in ("q", "v", "u", "a")]
        return self._function(
            "residual_jacobians", ["q", "v", "a", "u", "t", "c", "p"], jacobians, ["dRdq", "dRdqdot", "dRdu", "M"]
        )

    @functools.cached_property
    def jacobian_factors(self) -> ca.Function:
        """(q, qdot, qddot, u, t, c, p) -> the O(n_q) pieces of ``residual_jacobians``
        (``Assembly.factor_outputs``; a structure of free lengths only, not a crawler's reduction)."""
        outputs = self.assembly.factor_outputs()
        return self._function(
            "jacobian_factors", ["q", "v", "a", "u", "t", "c", "p"], outputs, [f"factor_{k}" for k in range(len(outputs))]
        )

    @functools.cached_property
    def static(self) -> ca.Function:
        """(q, u, p) -> (f, K = df/dq, B = df/du) at rest (q' = q'' = 0, t = 0, undamped): the
        stationkeeping equations and their Jacobians on a circular orbit."""
        a = self.assembly
        sym = a.symbols
        structured = a.jacobians
        at_rest = ca.Function(
            "at_rest", [sym[k] for k in ("q", "v", "a", "u", "t", "c", "p")], [a.residual, structured["q"], structured["u"]]
        )
        q, u, p = (ca.MX.sym(k, *sym[k].shape) for k in ("q", "u", "p"))
        zero = ca.MX.zeros(a.n_q)
        residual, stiffness, inputs = at_rest(q, zero, zero, u, 0.0, 0.0, p)
        return ca.Function("static", [q, u, p], [-residual, -stiffness, -inputs], ["q", "u", "p"], ["f", "K", "B"])

    @functools.cached_property
    def parameter_jacobian(self) -> ca.Function:
        sym = self.assembly.symbols
        return self._function(
            "parameter_jacobian", ["q", "v", "a", "u", "t", "c", "p"], [ca.jacobian(self.assembly.residual, sym["p"])], ["dRdp"]
        )

    @functools.cached_property
    def mass_matrix(self) -> ca.Function:
        sym = self.assembly.symbols
        # R is linear in q'' with a coefficient M(q, t) that depends on nothing else.
        jacobian = self._function("dRdqddot", ["q", "v", "a", "u", "t", "c", "p"], [self.assembly.jacobians["a"]], ["M"])
        q, t, p = (ca.MX.sym(k, *sym[k].shape) for k in ("q", "t", "p"))
        zero_q, zero_u = ca.MX.zeros(self.assembly.n_q), ca.MX.zeros(self.assembly.n_u)
        return ca.Function("M", [q, t, p], [jacobian(q, zero_q, zero_q, zero_u, t, 0.0, p)], ["q", "t", "p"], ["M"])

    @functools.cached_property
    def forces(self) -> ca.Function:
        q, v, u, t, c, p = (ca.MX.sym(k, *self.assembly.symbols[k].shape) for k in ("q", "v", "u", "t", "c", "p"))
        forces = -self.residual(q, v, ca.MX.zeros(self.assembly.n_q), u, t, c, p)
        return ca.Function("f", [q, v, u, t, c, p], [forces], ["q", "qdot", "u", "t", "c", "p"], ["f"])

    @functools.cached_property
    def state_derivative(self) -> ca.Function:
        n = self.assembly.n_q
        x, u, t, c, p = (
            ca.MX.sym("x", 2 * n),
            ca.MX.sym("u", self.assembly.n_u),
            ca.MX.sym("t"),
            ca.MX.sym("c"),
            ca.MX.sym("p", len(self.parameter_names)),
        )
        q, v = x[:n], x[n:]
        acceleration = ca.solve(self.mass_matrix(q, t, p), self.forces(q, v, u, t, c, p))
        return ca.Function("xdot", [x, u, t, c, p], [ca.vertcat(v, acceleration)], ["x", "u", "t", "c", "p"], ["xdot"])

    @functools.cached_property
    def hamiltonian(self) -> ca.Function:
        a = self.assembly
        lagrangian = a.kinetic - a.gravity - a.elastic
        value = ca.dot(a.symbols["v"], ca.gradient(a.kinetic, a.symbols["v"])) - lagrangian
        return self._function("H", ["q", "v", "t", "p"], [value], ["H"])

    @functools.cached_property
    def energies(self) -> ca.Function:
        a = self.assembly
        return self._function("energies", ["q", "v", "t", "p"], [a.kinetic, a.gravity, a.elastic], ["T", "U_g", "U_e"])

    @functools.cached_property
    def dissipation(self) -> ca.Function:
        return self._function("dissipation", ["q", "v", "t", "p"], [self.assembly.dissipation], ["D"])

    @functools.cached_property
    def body_positions(self) -> ca.Function:
        return self._function("R", ["q", "t", "p"], [self.assembly.positions], ["R"])

    @functools.cached_property
    def body_velocities(self) -> ca.Function:
        sym = self.assembly.symbols
        positions = ca.vec(self.assembly.positions)
        rate = ca.jtimes(positions, ca.vertcat(sym["q"], sym["t"]), ca.vertcat(sym["v"], 1.0))
        return self._function("V", ["q", "v", "t", "p"], [ca.reshape(rate, 3, self.structure.n_bodies)], ["V"])

    @functools.cached_property
    def tether_point(self) -> ca.Function:
        sym = self.assembly.symbols
        s = ca.MX.sym("s")
        points = self.assembly.tether_points(s)
        return ca.Function("tether_point", [sym["q"], sym["t"], s, sym["p"]], [points], ["q", "t", "s", "p"], ["r"])

    @functools.cached_property
    def tension(self) -> ca.Function:
        return self._function("tension", ["q", "t", "p"], [self.assembly.tension], ["tension"])

    @functools.cached_property
    def tether_tension(self) -> ca.Function:
        from tethercontrol.model.rigid_tension import tether_tension

        # A reduced (crawler) assembly takes it from its full structure's Function.
        tension = getattr(self.assembly, "tether_tension", None)
        tension = tether_tension(self, model_functions) if tension is None else tension
        return self._function("tether_tension", ["q", "v", "a", "u", "t", "c", "p"], [tension], ["tension"])

    @functools.cached_property
    def crawler_drive(self) -> ca.Function:
        from tethercontrol.model.crawler_reduction import crawler_drives

        drives = crawler_drives(self, model_functions)
        return self._function("crawler_drive", ["q", "v", "a", "u", "t", "c", "p"], [drives], ["drive"])

    @functools.cached_property
    def lengths(self) -> ca.Function:
        return self._function("lengths", ["q", "t", "p"], [self.assembly.lengths], ["l"])

    @functools.cached_property
    def masses(self) -> ca.Function:
        return self._function("masses", ["q", "t", "p"], [self.assembly.masses], ["m"])

    @functools.cached_property
    def orbit(self) -> ca.Function:
        return self._function("orbit", ["t", "p"], list(self.assembly.orbit), ["rate", "alpha0", "true_anomaly"])

    @functools.cached_property
    def stretches(self) -> ca.Function:
        return self._function("stretches", ["q"], [self.assembly.stretches], ["stretch"])

    def cached(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """A memo shared by every model of this structure (e.g. the simulator's DAE of a controller
        structure): ``build()`` runs once per ``key``."""
        if key not in self._derived:
            self._derived[key] = build()
        return self._derived[key]

    def expanded(self, name: str) -> ca.Function:
        """The SX form of Function ``name`` (inlined templates; for evaluation on SX symbols)."""
        if name not in self._expanded:
            self._expanded[name] = getattr(self, name).expand()
        return self._expanded[name]

    def specialised(self, name: str, p: tuple[float, ...]) -> ca.Function:
        """Function ``name`` with the parameter values ``p`` folded in as constants (SX, no p input)."""
        key = ("specialised", name, p)
        if key not in self._derived:
            function = getattr(self, name)
            if function.name_in()[-1] != "p":  # nothing to fold
                return function
            inputs = function.mx_in()[:-1]
            outputs = function.call([*inputs, ca.DM(p)])
            self._derived[key] = ca.Function(name, inputs, outputs, function.name_in()[:-1], function.name_out()).expand()
        return self._derived[key]


# Coordinates from which Model.jacobian_arrays assembles in numpy: at 101 bodies (500) the MX route
# costs 0.2 s, at 201 (1,000) 1.9 s, at 1,001 (5,000) 75 s.
FACTORED_FROM = 500

_INPUT_NAMES = {"q": "q", "v": "qdot", "a": "qddot", "u": "u", "t": "t", "c": "c", "p": "p"}


@functools.cache
def model_functions(structure: Structure, parameter_names: tuple[str, ...]) -> ModelFunctions:
    """The Functions of a structure, built once per process and shared by its models."""
    return ModelFunctions(structure, parameter_names)


class BoundFunction:
    """A model Function with the model's parameter vector filled in as its last input: call it with
    the other inputs, numeric (numpy, DM) or symbolic (MX, or SX through the expanded form). For a
    specialised model the parameters are constants inside the (SX) Function instead."""

    def __init__(self, functions: ModelFunctions, name: str, p: np.ndarray, specialise: bool, mapped: int | None = None):
        self._functions, self.name, self._p, self._specialise, self._mapped = functions, name, p, specialise, mapped

    def _target(self, symbolic_sx: bool) -> ca.Function:
        if self._specialise:
            function = self._functions.specialised(self.name, tuple(self._p))
        else:
            function = self._functions.expanded(self.name) if symbolic_sx else getattr(self._functions, self.name)
        return function if self._mapped is None else function.map(self._mapped)

    def _takes_p(self) -> bool:
        return not self._specialise and getattr(self._functions, self.name).name_in()[-1] == "p"

    def __call__(self, *args):
        function = self._target(any(isinstance(a, ca.SX) for a in args))
        return function(*args, ca.DM(self._p)) if self._takes_p() else function(*args)

    def numeric(self, *args) -> list[np.ndarray]:
        """The outputs for numeric inputs (numbers, numpy arrays) as 2-D numpy arrays, as ``np.array``
        makes of each DM, written by CasADi straight into them (``numeric.py``)."""
        function = self._target(False)
        values = [*args, self._p] if self._takes_p() else list(args)
        if self._mapped is not None or not all(function.sparsity_in(i).is_dense() for i in range(len(values))):
            return [np.array(out) for out in function(*values)]
        if self.__dict__.get("_dense_of") is not function:  # built once per model
            self._dense, self._dense_of = numeric.densified(function), function
        return numeric.evaluate(self._dense, values)

    def map(self, count: int) -> BoundFunction:
        """Evaluate at ``count`` points at once (columns), like ``casadi.Function.map``."""
        return BoundFunction(self._functions, self.name, self._p, self._specialise, count)


def model_of(system: object, field: str = "system") -> Model:
    """``system`` itself when it is a :class:`Model`, else the Model of a :class:`TetheredSystem`;
    anything else (a file name, None, an orbit) is an InputError naming ``field``."""
    if isinstance(system, Model):
        return system
    if not isinstance(system, TetheredSystem):
        hint = "; load a system file with tc.load_system(path)" if isinstance(system, (str, Path)) else ""
        raise InputError(field, f"must be a TetheredSystem or its Model (got {type(system).__name__}: {system!r:.80}){hint}")
    return Model(system)


class Model:
    """The nonlinear model of a :class:`TetheredSystem` (module docstring).

    Bound Functions (the model's own parameters filled in): ``mass_matrix(q, t)``,
    ``forces(q, qdot, u, t, c)``, ``state_derivative(x, u, t, c)``, ``residual(q, qdot, qddot, u, t,
    c)``, ``residual_jacobians(q, qdot, qddot, u, t, c)``, ``hamiltonian(q, qdot, t)``,
    ``energies(q, qdot, t)``, ``body_positions(q, t)``, ``body_velocities(q, qdot, t)``,
    ``tether_point(q, t, s)``, ``tension(q, t)``, ``lengths(q, t)``, ``masses(q, t)``, ``orbit(t)``,
    ``stretches(q)`` (see :class:`ModelFunctions`).

    ``u`` holds the reel tension of each tension-controlled tether (``tension_j``, N) followed by a
    thrust force on every body (``thrust_i_x``, ``_y``, ``_z``; N, orbital frame).
    ``parameter_names`` and ``p`` are the system's parameters (``parameters.py``).

    Parameters
    ----------
    system
        The system to model.
    specialise
        Fold the numbers into the Functions as constants (the simulator's compiled library is then
        keyed by them too): the route of a model built for one system only, kept as the independent
        reference that parameterised models are tested against.

    Attributes
    ----------
    system : TetheredSystem
        The system.
    coordinates : Coordinates
        The generalised coordinates' layout; ``names`` are their names (docs/conventions.md).
    n_q, n_u : int
        Number of coordinates and of inputs.
    input_names : tuple of str
        ``tension_j`` of every tension-controlled tether, then ``thrust_i_x|y|z`` of every body [N].
    tension_tethers : tuple of int
        The tension-controlled tethers, 1-based.
    parameter_names : tuple of str
        The system's parameters by system-file path (``tethercontrol.system.parameters``).
    p : numpy.ndarray
        Their values [SI], in that order.
    functions : ModelFunctions
        The structure's CasADi Functions, each with p as its last input.
    """

    BOUND = (
        "static",
        "jacobian_factors",
        "mass_matrix",
        "forces",
        "state_derivative",
        "residual",
        "residual_jacobians",
        "parameter_jacobian",
        "hamiltonian",
        "energies",
        "dissipation",
        "body_positions",
        "body_velocities",
        "tether_point",
        "tension",
        "tether_tension",
        "crawler_drive",
        "lengths",
        "masses",
        "orbit",
        "stretches",
    )

    def __init__(self, system: TetheredSystem, *, specialise: bool = False):
        self.system = system
        self.specialise = specialise
        self.structure = structure_of(system)
        table = parameter_table(system)
        self.parameter_names: tuple[str, ...] = tuple(name for name, _ in table)
        self.p = np.array([value for _, value in table])
        self.functions = model_functions(self.structure, self.parameter_names)
        self.coordinates = Coordinates(system)
        self.n_q = len(self.coordinates)
        self.tension_tethers = tension_tethers(system)
        self.input_names = input_names(system)
        self.n_u = len(self.input_names)

    def __reduce__(self):
        """Pickled as its system and ``specialise``: the Functions are rebuilt on load (once per
        structure and process; the compiled libraries come from the cache), so a model travels to a
        worker process or a file (CasADi Functions themselves do not pickle)."""
        return (type(self), (self.system,), {"specialise": self.specialise})

    def __setstate__(self, state: dict) -> None:
        if state["specialise"]:
            self.__init__(self.system, specialise=True)  # type: ignore[misc]

    def __getattr__(self, name: str) -> Any:
        if name in Model.BOUND:
            bound = BoundFunction(self.functions, name, self.p, self.specialise)
            self.__dict__[name] = bound
            return bound
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def cached(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """The model's memo of things derived from it (its stationkeeping reference, compiled DAEs,
        ...): ``build()`` runs once per ``key`` and its result is kept with the model."""
        store = self.__dict__.setdefault("_derived", {})
        if key not in store:
            store[key] = build()
        return store[key]

    @property
    def time_invariant(self) -> bool:
        """True on a circular orbit with no prescribed length law (equilibria exist only then)."""
        return self.system.orbit.is_circular and all(t.length_control != "prescribed" for t in self.system.tethers)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Coordinate names in model order (``theta_1``, ``phi_1``, ``xi_1_1``, ...)."""
        return self.coordinates.names

    names = renamed("names", "coordinate_names")

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the state x = [q; qdot]: the coordinates, then their ``_dot`` rates."""
        return self.coordinates.names + self.coordinates.velocity_names

    def zero_input(self) -> np.ndarray:
        """u = 0 (no reel tension, no thrust) [N]."""
        return np.zeros(self.n_u)

    def jacobian_arrays(self, q, qdot, qddot, u, t=0.0, c=0.0, wrt="qvau", diagonal=False, factored=False) -> dict:
        """``residual_jacobians`` at one point as numpy arrays, by key: ``q`` dR/dq, ``v`` dR/dqdot,
        ``a`` M = dR/dqddot, ``u`` dR/du (those named in ``wrt``; ``diagonal``: only the diagonals
        of the n_q x n_q ones). A parameterised model of free lengths with :data:`FACTORED_FROM`
        coordinates or more assembles them in numpy from the structured factors, never building the
        n_q x n_q MX graph of ``residual_jacobians`` (``factored``: q, v and a then come as
        ``FactoredMatrix``); the others evaluate that graph. The routes agree to round-off (3e-16 of
        each matrix's largest entry); below the threshold the numbers stay bit for bit as before."""
        if self.specialise or not isinstance(self.functions.assembly, Assembly) or self.n_q < FACTORED_FROM:
            values = dict(zip("qvua", self.residual_jacobians.numeric(q, qdot, qddot, u, t, c), strict=True))
            return {k: np.diag(v).copy() if diagonal and k != "u" else v for k, v in values.items() if k in wrt}
        matrices = self.functions.assembly.factored_jacobians(self.jacobian_factors.numeric(q, qdot, qddot, u, t, c), wrt)
        return matrices if factored else densified(matrices, diagonal)

    def acceleration(self, q, qdot, u=None, t: float = 0.0, c: float = 0.0) -> np.ndarray:
        """q'' = M^-1 f at one state (numpy in, numpy out).

        Parameters
        ----------
        q, qdot
            Coordinates [rad, m] and rates [rad/s, m/s], model order.
        u
            Inputs, absolute [N]; default: zero.
        t
            Time [s].
        c
            Rayleigh damping coefficient of Eq. (21) [s].

        Returns
        -------
        numpy.ndarray
            q'' [rad/s^2, m/s^2].
        """
        u = self.zero_input() if u is None else u
        mass = np.array(self.mass_matrix(q, t))
        force = np.array(self.forces(q, qdot, u, t, c)).ravel()
        return np.linalg.solve(mass, force)
