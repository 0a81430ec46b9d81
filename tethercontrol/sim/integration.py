"""The simulator's DAE and its integration by IDAS: ``dae_function`` builds (and compiles, once per
model, controller and actuator structure) the index-1 DAE  q' = v,  v' = a,  0 = M(q,t) a - f,
with the actuators' lag states after [q; v] (expanded to SX up to ``EXPANDED_UP_TO`` coordinates,
MX above; a long chain's plain DAE carries the structured Newton matrix of ``newton_matrix.py``);
``Integrator`` integrates it between given times from consistent accelerations, keeping count of
IDAS's work (``sim/simulator.py`` decides where the calls start and end). Native solver output is
captured (``solver_output``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol import solver_output
from tethercontrol.model.compiled import compiled
from tethercontrol.model.distributed_load import DistributedLoad, digest
from tethercontrol.model.perturbation_forces import perturbation_function, perturbation_key
from tethercontrol.model.plant import Model
from tethercontrol.sim.actuation import accelerated, actuator_parameters, lag_rate, lagged_rows
from tethercontrol.sim.contract import ContinuousController, controlled_rows, with_controlled
from tethercontrol.sim.jacobian_blocks import jacobian_blocks
from tethercontrol.sim.newton_matrix import companions, uses_structured
from tethercontrol.system.actuator_declarations import Actuator

# Coordinates up to which the DAE is expanded to SX before code generation (common subexpressions
# shared across the inlined templates: a third of the MX form's evaluation time for the 21-body
# probe). Above, the MX form keeps the templates as functions: the 81-body DAE generates and compiles
# in seconds instead of minutes (docs/decisions.md).
EXPANDED_UP_TO = 200
# Outside the structured route the library holds IDAS's Jacobian blocks by the name it asks for (jacF,
# from the forward derivative): setting an integrator up no longer colours CasADi's own, 4.3 ms ->
# 0.3 ms for TECS at every sample of a sampled loop (sim/jacobian_blocks.py). False: CasADi's own, as
# before (another library; benchmarks/sampled_loop.py compares the two).
JACOBIAN_BLOCKS = True


@dataclass(frozen=True)
class Setup:
    x0: np.ndarray
    inputs: np.ndarray
    damping: float


@dataclass(frozen=True)
class Dae:
    compiled: ca.Function  # (t, x, z, p, u) -> (ode, alg, quad, zero); p = [c; model parameters; controller's; actuators']
    applied: ca.Function  # (x, t, p_c, u) -> the input the plant sees: the commands, the actuators' forces where lagged
    commanded: ca.Function  # (x, t, p_c, u) -> the commands: u with the controller's inputs set
    parameters: np.ndarray  # the controller's parameter values
    sets_inputs: bool  # a continuous law or an actuator: else the plant sees the held inputs as they are
    lagged: tuple[int, ...]  # the inputs the actuators drive (their forces are the states after [q; v])
    actuator_parameters: np.ndarray  # [omega; rate limit; k; acceleration limit] (sim/actuation.py)
    limited: tuple[int, ...] = ()  # the actuators with an acceleration limit (their rates follow the forces in x)
    perturbations: ca.Function | None = None  # Q(q, q', t) of J2, drag and a distributed load, or None


def dae_function(
    model: Model,
    controller: ContinuousController | None,
    actuators: tuple[Actuator, ...] = (),
    load: DistributedLoad | None = None,
) -> Dae:
    """The DAE x = [q; v], z = a: q' = v, v' = a, 0 = R(q, v, a, u', t, c, p) with the model's residual
    R = M a - f, where u' is the held input u with the controller's inputs set to law(x, t, p_c); DAE
    parameters [c; p; p_c]. With actuators, x = [q; v; w] and u' has the forces w on the lagged inputs,
    w' the lags of ``sim/actuation.py`` (parameters [c; p; p_c; p_a]). The system's perturbations and a
    distributed ``load`` (``model.perturbation_forces``) add their generalised forces to f. Built and
    compiled once per model structure, controller structure, lagged inputs and perturbations
    (``compiled.py``; a load by its digest), shared by every model of that structure."""
    values = np.zeros(0) if controller is None else np.asarray(controller.parameters(), float).ravel()
    rows = controlled_rows(model, controller)
    lagged, limited = lagged_rows(model, actuators), accelerated(actuators)
    shape = (lagged, limited) if limited else lagged  # the compiled function's key: as before without rate states
    key = None if controller is None else controller.structure()
    functions = model.functions
    n, m = model.n_q, len(lagged)
    states = 2 * n + m + len(limited)
    perturbations = perturbation_function(model, load)

    def commanded_function() -> ca.Function:
        x, t, p_c, u = ca.SX.sym("x", states), ca.SX.sym("t"), ca.SX.sym("p_c", values.size), ca.SX.sym("u", model.n_u)
        law = (
            ca.SX(0, 1)
            if controller is None
            else controller.law(model, x if controller.actuators is not None else x[: 2 * n], t, p_c)
        )
        if law.shape != (len(rows), 1):
            raise ValueError(
                f"controller.law: must return {len(rows)} inputs, one per controller.input_names (got shape {law.shape})"
            )
        return ca.Function("applied", [x, t, p_c, u], [with_controlled(u, rows, law)], ["x", "t", "p_c", "u"], ["u_applied"])

    def applied_function(commanded: ca.Function) -> ca.Function:
        if not lagged:
            return commanded
        x, t, p_c, u = commanded.sx_in()
        forces = ca.vertsplit(x[2 * n : 2 * n + m])
        return ca.Function("applied", [x, t, p_c, u], [with_controlled(commanded(x, t, p_c, u), lagged, forces)])

    expanded = n <= EXPANDED_UP_TO

    def dae_form(commanded: ca.Function, applied: ca.Function) -> ca.Function:
        symbol = ca.SX if expanded else ca.MX
        x, a, u = symbol.sym("x", states), symbol.sym("a", n), symbol.sym("u", model.n_u)
        t, c, p, p_c = symbol.sym("t"), symbol.sym("c"), symbol.sym("p", model.p.size), symbol.sym("p_c", values.size)
        p_a = symbol.sym("p_a", 2 * (m + len(limited)))
        residual_function = functions.expanded("residual") if expanded else functions.residual
        residual = residual_function(x[:n], x[n : 2 * n], a, applied(x, t, p_c, u), t, c, p)
        if perturbations is not None:  # M a = f + Q: numbers folded in, keyed by them
            residual -= perturbations(x[:n], x[n : 2 * n], t)
        if model.specialise:  # the numbers as constants, folded into the code
            residual = ca.substitute(residual, p, ca.DM(model.p))
        # Common subexpressions of the inlined tether templates shared: half the instructions.
        residual = ca.cse(residual)
        empty = symbol(0, 1)
        ode = ca.vertcat(x[n : 2 * n], a)
        if lagged:
            command = commanded(x, t, p_c, u)
            ode = ca.vertcat(ode, lag_rate(ca.vertcat(*[command[k] for k in lagged]), x[2 * n :], p_a, limited))
        return ca.Function(
            "tc_dae", [t, x, a, ca.vertcat(c, p, p_c, p_a), u], [ode, residual, empty, empty],
            ["t", "x", "z", "p", "u"], ["ode", "alg", "quad", "zero"],
        )  # fmt: skip

    values_key = tuple(model.p) if model.specialise or perturbations is not None else None
    if perturbations is not None:
        values_key = (values_key, perturbation_key(model)) + (() if load is None else (digest(perturbations),))

    structured = uses_structured(model, plain=not rows and not lagged and perturbations is None)
    blocks = JACOBIAN_BLOCKS and not structured

    def build() -> tuple[ca.Function, ca.Function, ca.Function]:
        commanded = commanded_function()
        applied = applied_function(commanded)
        extra = (lambda f: companions(model, f)) if structured else jacobian_blocks if blocks else None
        dae = compiled(
            "tc_dae",
            (model.structure, key, rows, values_key, shape)
            + (("structured Newton matrix",) if structured else ("jacF",) if blocks else ())
            + (() if expanded else ("MX",)),
            lambda: dae_form(commanded, applied),
            # The structured library's fwd<K>_tc_dae, K = 1..64, stand in for CasADi's forward derivative.
            derivatives=() if structured else ("forward",),
            companions=extra,
        )
        return dae, applied, commanded

    dae, applied, commanded = functions.cached(("dae", key, rows, values_key, shape, structured, expanded, blocks), build)
    return Dae(
        dae, applied, commanded, values, bool(rows or lagged), lagged, actuator_parameters(actuators), limited, perturbations
    )


class Integrator:
    """Integrates the DAE between given times from a consistent (x, z)."""

    def __init__(self, model: Model, dae: Dae, setup: Setup, rtol: float, atol: float, max_steps: int):
        self.model, self.dae, self.setup = model, dae, setup
        self.parameters = np.concatenate([[setup.damping], model.p, dae.parameters, dae.actuator_parameters])
        # LAPACK's dense LU for IDAS's Newton systems: its Jacobian is dense (the coupling sums), where
        # CasADi's default sparse LU took 1.4x as long over the 21-body probe's librations.
        self.options = {
            "abstol": atol, "reltol": rtol, "max_num_steps": max_steps, "calc_ic": False, "linear_solver": "lapacklu",
        }  # fmt: skip
        # The accelerations (algebraic) follow from q and q'. With a driven crawler they are left out of
        # IDAS's error test: kept in, restarts of a climb crawled (16,700 steps and 27,000 Jacobians
        # instead of 2,100 and 120 over 2,500 s, benchmarks/crawler.py); for every other system they
        # stay in, as the closed-loop baselines were computed.
        if model.structure.driven_crawlers:
            self.options["suppress_algebraic"] = True
        self.stats = {"steps": 0, "residual_evaluations": 0, "jacobian_evaluations": 0, "integrator_calls": 0}
        self.step: float | None = None  # the step size [s] the last call ended with
        self.perturbations = dae.perturbations

    def applied(self, x: np.ndarray, t: float, u: np.ndarray) -> np.ndarray:
        if not self.dae.sets_inputs:
            return np.array(u, float)
        return np.array(self.dae.applied(x, t, self.dae.parameters, u)).ravel()

    def consistent_z(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        n, model = self.model.n_q, self.model
        a = model.acceleration(x[:n], x[n : 2 * n], self.applied(x, t, u), t, self.setup.damping)
        if self.perturbations is None:
            return a
        q = x[:n]
        extra = np.array(self.perturbations(q, x[n : 2 * n], t)).ravel()
        return a + np.linalg.solve(np.array(model.mass_matrix(q, t)), extra)

    def state_rate(self, t: float, x: np.ndarray, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x' = [v; a; w'] at (t, x, z) under the held ``u``: IDAS's consistent initial derivatives."""
        n, dae = self.model.n_q, self.dae
        if not dae.lagged:
            return np.concatenate([x[n:], z])
        command = np.array(dae.commanded(x, t, dae.parameters, u)).ravel()[list(dae.lagged)]
        return np.concatenate([x[n : 2 * n], z, lag_rate(command, x[2 * n :], dae.actuator_parameters, dae.limited)])

    def run(
        self, t0: float, times: np.ndarray, x: np.ndarray, z: np.ndarray, u: np.ndarray, *, keep_step: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        # Consistent initial derivatives [v; a; w']: IDAS would otherwise start from zero and can exhaust
        # its error-test failures at t0 when the accelerations are large.
        options = dict(self.options, init_xdot=self.state_rate(t0, x, z, u).tolist())
        if keep_step and self.step is not None:
            # Where nothing jumps (an output chunk's end), start from the step size the last call ended
            # with: a restart otherwise ramps up from IDAS's tiny first step again (the 21-body probe at
            # rest: 200 steps and 170 Jacobian setups per orbit in ten calls, 46 and 33 kept;
            # docs/decisions.md). After an input or a law's acceleration jumps, IDAS starts afresh: a
            # large first step there can exhaust its error-test failures.
            options["step0"] = self.step
        integrator = ca.integrator("tc_sim", "idas", self.dae.compiled, t0, list(times), options)
        # Through numpy buffers (column-major n x len(times) is C-order len(times) x n): converting
        # CasADi's 300 x 4000 outputs costs 0.1 s, as long as the 21-body probe's integration at rest.
        states, accelerations = np.empty((len(times), x.size)), np.empty((len(times), z.size))
        buffer, evaluate = integrator.buffer()
        inputs = {"x0": x, "z0": z, "p": self.parameters, "u": np.tile(u, (len(times), 1))}
        # The buffer holds bare pointers: every array (and its view) is kept alive here until the call returns.
        views = {name: memoryview(np.ascontiguousarray(value, float)) for name, value in inputs.items()}
        views |= {"xf": memoryview(states), "zf": memoryview(accelerations)}
        for name in inputs:
            buffer.set_arg(integrator.index_in(name), views[name])
        buffer.set_res(integrator.index_out("xf"), views["xf"])
        buffer.set_res(integrator.index_out("zf"), views["zf"])
        with solver_output.captured():
            evaluate()
        stats = buffer.stats()
        last = float(stats.get("hcur", np.nan))
        self.step = last if np.isfinite(last) and last > 0.0 else None
        self.stats["steps"] += int(stats.get("nsteps", 0))
        self.stats["residual_evaluations"] += int(stats.get("nfevals", 0))
        self.stats["jacobian_evaluations"] += int(stats.get("nlinsetups", 0))  # IDAS linear-solver setups
        self.stats["integrator_calls"] += 1
        return states, accelerations
