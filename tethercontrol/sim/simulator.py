"""Nonlinear simulation of a tethered system: ``tc.simulate(system, duration, ...)``.

Method (chosen by measurement, benchmarks/simulate.py; docs/decisions.md): the equations
M(q,t) q'' = f are integrated as the index-1 DAE  q' = v,  v' = a,  0 = M(q,t) a - f(q,v,u,t)  with
SUNDIALS IDAS (variable-order BDF, the Gear method of the paper) through CasADi; the residual and its
exact Jacobian are compiled to C once per model and cached (``model/compiled.py``). Writing the DAE
instead of the ODE a = M^-1 f keeps the Jacobian small (no symbolic inverse of M).

The run restarts the integrator at output chunks, controller samples and the breakpoints of length
laws, each time from consistent accelerations; a controller (``sim/contract.py``) is integrated in
the DAE or held between samples; the physical guards and the result's quantities are in
``sim/recording.py``. Native solver output never reaches the console: every integrator call runs
inside ``solver_output.captured()``, and a failure becomes one line in :class:`SimulationError`.
"""

from __future__ import annotations

import numbers
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol import checks, solver_output
from tethercontrol.analysis.equilibrium import reference_equilibrium
from tethercontrol.analysis.linear import damping_coefficient
from tethercontrol.errors import InputError
from tethercontrol.model.compiled import compiled
from tethercontrol.model.perturbation_forces import perturbation_function, perturbation_key
from tethercontrol.model.plant import Model, model_of
from tethercontrol.model.surface import require_above_surface
from tethercontrol.sim.actuation import Delivery, accelerated, actuator_parameters, lag_rate, lagged_rows
from tethercontrol.sim.contract import (
    ContinuousController,
    MeasuredController,
    SampledController,
    check_controller,
    check_latencies,
    checked_input,
    controlled_rows,
    controller_events,
    with_controlled,
)
from tethercontrol.sim.measurement import Readings
from tethercontrol.sim.recording import Recorder, record_chunk, run_guards
from tethercontrol.sim.result import SimulationError, SimulationResult
from tethercontrol.system.actuator_declarations import Actuator, checked_actuators
from tethercontrol.system.definition import InitialConditions, TetheredSystem

DEFAULT_OUTPUTS = 4001


@dataclass(frozen=True)
class _Setup:
    x0: np.ndarray
    inputs: np.ndarray
    damping: float


def _setup(model: Model, initial, inputs, damped: bool | None) -> _Setup:
    system = model.system
    reference, eq = reference_equilibrium(model)
    if not system.orbit.is_circular:  # the equilibrium checked its circular orbit; this one dips to perigee
        require_above_surface(reference, eq.state[: model.n_q], system.orbit, "at the stationkeeping equilibrium at perigee")
    x0 = _initial_state(model, system.initial if initial is None else initial, eq.state[: model.n_q])
    n = model.n_q
    InitialConditions(
        dict(zip(model.coordinate_names, x0[:n], strict=True)), dict(zip(model.coordinate_names, x0[n:], strict=True))
    ).validate()
    u = eq.inputs.copy() if inputs is None else _input_vector(model, inputs, eq.inputs)
    use_damping = system.structural_damping_ratio > 0.0 if damped is None else damped
    c = damping_coefficient(reference, eq, system.structural_damping_ratio or None) if use_damping else 0.0
    return _Setup(x0, u, c)


INITIAL_FORMS = (
    "None, a mapping of coordinate names to values (e.g. {'theta_1': 0.05, 'theta_1_dot': 1e-4}), "
    "an InitialConditions, or a full state x = [q; qdot]"
)


def _initial_state(model: Model, initial, q_equilibrium: np.ndarray) -> np.ndarray:
    """x0 = [q; qdot] [SI] from ``initial`` (see ``simulate``): a full state as given, or the
    equilibrium at rest with the named coordinates and rates replaced."""
    if isinstance(initial, (np.ndarray, list, tuple)):
        try:
            x0 = np.asarray(initial, float)
        except (TypeError, ValueError):
            raise InputError("initial", f"a full state x = [q; qdot] must be numbers (got {initial!r:.80})") from None
        if x0.shape != (2 * model.n_q,):
            raise InputError(
                "initial",
                f"a full state x = [q; qdot] has {2 * model.n_q} values (got shape {x0.shape}); or give {INITIAL_FORMS}",
            )
        return x0
    if isinstance(initial, InitialConditions):
        values = {**initial.q, **{f"{name.removesuffix('_dot')}_dot": v for name, v in initial.qdot.items()}}
    elif isinstance(initial, Mapping):
        values = dict(initial)
    else:
        raise InputError("initial", f"must be {INITIAL_FORMS} (got {type(initial).__name__}: {initial!r:.80})")
    known = (*model.coordinate_names, *model.coordinates.velocity_names)
    unknown = [name for name in values if name not in known]
    if unknown:
        raise InputError("initial", f"unknown coordinates {unknown}; available: {', '.join(known)}")
    x0 = np.concatenate([q_equilibrium, np.zeros(model.n_q)])
    for name, value in values.items():
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise InputError(f"initial[{name!r}]", f"must be a number [SI] (got {value!r})")
        x0[known.index(name)] = float(value)
    return x0


def _input_vector(model: Model, inputs, nominal: np.ndarray) -> np.ndarray:
    """The held input: a full vector as given, or the nominal one with the named entries replaced."""
    if isinstance(inputs, Mapping):
        checks.names(list(inputs), "inputs", model.input_names, what="input")
        u = nominal.copy()
        for name, value in inputs.items():
            u[model.input_names.index(name)] = checks.finite_number(value, f"inputs[{name!r}]")
        return u
    if isinstance(inputs, str):
        raise InputError("inputs", f"must be a mapping of input names to values [N] or {model.n_u} values (got {inputs!r})")
    u = np.asarray(inputs, float)
    if u.shape != (model.n_u,):
        raise InputError("inputs", f"expected {model.n_u} values, one per model.input_names (got shape {u.shape})")
    if not np.all(np.isfinite(u)):
        raise InputError("inputs", "must be finite [N]")
    return u


@dataclass(frozen=True)
class _Dae:
    compiled: ca.Function  # (t, x, z, p, u) -> (ode, alg, quad, zero); p = [c; model parameters; controller's; actuators']
    applied: ca.Function  # (x, t, p_c, u) -> the input the plant sees: the commands, the actuators' forces where lagged
    commanded: ca.Function  # (x, t, p_c, u) -> the commands: u with the controller's inputs set
    parameters: np.ndarray  # the controller's parameter values
    sets_inputs: bool  # a continuous law or an actuator: else the plant sees the held inputs as they are
    lagged: tuple[int, ...]  # the inputs the actuators drive (their forces are the states after [q; v])
    actuator_parameters: np.ndarray  # [omega; rate limit; k; acceleration limit] (sim/actuation.py)
    limited: tuple[int, ...] = ()  # the actuators with an acceleration limit (their rates follow the forces in x)


def _dae_function(model: Model, controller: ContinuousController | None, actuators: tuple[Actuator, ...] = ()) -> _Dae:
    """The DAE x = [q; v], z = a: q' = v, v' = a, 0 = R(q, v, a, u', t, c, p) with the model's residual
    R = M a - f, where u' is the held input u with the controller's inputs set to law(x, t, p_c); DAE
    parameters [c; p; p_c]. With actuators, x = [q; v; w] and u' has the forces w on the lagged inputs,
    w' the lags of ``sim/actuation.py`` (parameters [c; p; p_c; p_a]). Built and compiled once per model
    structure, controller structure and lagged inputs (``compiled.py``), shared by every model of that
    structure."""
    values = np.zeros(0) if controller is None else np.asarray(controller.parameters(), float).ravel()
    rows = controlled_rows(model, controller)
    lagged, limited = lagged_rows(model, actuators), accelerated(actuators)
    shape = (lagged, limited) if limited else lagged  # the compiled function's key: as before without rate states
    key = None if controller is None else controller.structure()
    functions = model.functions
    n, m = model.n_q, len(lagged)
    states = 2 * n + m + len(limited)
    perturbations = perturbation_function(model)

    def commanded_function() -> ca.Function:
        x, t, p_c, u = ca.SX.sym("x", states), ca.SX.sym("t"), ca.SX.sym("p_c", values.size), ca.SX.sym("u", model.n_u)
        law = ca.SX(0, 1) if controller is None else controller.law(model, x[: 2 * n], t, p_c)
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

    def dae_function(commanded: ca.Function, applied: ca.Function) -> ca.Function:
        x, a, u = ca.SX.sym("x", states), ca.SX.sym("a", n), ca.SX.sym("u", model.n_u)
        t, c, p, p_c = ca.SX.sym("t"), ca.SX.sym("c"), ca.SX.sym("p", model.p.size), ca.SX.sym("p_c", values.size)
        p_a = ca.SX.sym("p_a", 2 * (m + len(limited)))
        residual = functions.expanded("residual")(x[:n], x[n : 2 * n], a, applied(x, t, p_c, u), t, c, p)
        if perturbations is not None:  # M a = f + Q: numbers folded in, keyed by them
            residual -= perturbations(x[:n], x[n : 2 * n], t)
        if model.specialise:  # the numbers as constants, folded into the code
            residual = ca.substitute(residual, p, ca.DM(model.p))
        # Common subexpressions of the inlined tether templates shared: half the instructions.
        residual = ca.cse(residual)
        empty = ca.SX(0, 1)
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
        values_key = (values_key, perturbation_key(model))

    def build() -> tuple[ca.Function, ca.Function, ca.Function]:
        commanded = commanded_function()
        applied = applied_function(commanded)
        dae = compiled("tc_dae", (model.structure, key, rows, values_key, shape), lambda: dae_function(commanded, applied))
        return dae, applied, commanded

    dae, applied, commanded = functions.cached(("dae", key, rows, values_key, shape), build)
    return _Dae(dae, applied, commanded, values, bool(rows or lagged), lagged, actuator_parameters(actuators), limited)


def _output_times(duration: float, t_eval) -> np.ndarray:
    if t_eval is None:
        return np.linspace(0.0, duration, DEFAULT_OUTPUTS)
    times = checks.times(t_eval, "t_eval", 0.0, duration)
    return times if times[0] == 0.0 else np.concatenate([[0.0], times])


class Integrator:
    """Integrates the DAE between given times from a consistent (x, z)."""

    def __init__(self, model: Model, dae: _Dae, setup: _Setup, rtol: float, atol: float, max_steps: int):
        self.model, self.dae, self.setup = model, dae, setup
        self.parameters = np.concatenate([[setup.damping], model.p, dae.parameters, dae.actuator_parameters])
        self.options = {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps, "calc_ic": False}
        # The accelerations (algebraic) follow from q and q'. With a driven crawler they are left out of
        # IDAS's error test: kept in, restarts of a climb crawled (16,700 steps and 27,000 Jacobians
        # instead of 2,100 and 120 over 2,500 s, benchmarks/crawler.py); for every other system they
        # stay in, as the closed-loop baselines were computed.
        if model.structure.driven_crawlers:
            self.options["suppress_algebraic"] = True
        self.stats = {"steps": 0, "residual_evaluations": 0, "jacobian_evaluations": 0, "integrator_calls": 0}
        self.step: float | None = None  # the step size [s] the last call ended with
        self.perturbations = perturbation_function(model)  # Q(q, q', t) of J2 and drag, or None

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
        with solver_output.captured():
            out = integrator(x0=x, z0=z, p=self.parameters, u=np.tile(u[:, None], (1, len(times))))
        stats = integrator.stats()
        last = float(stats.get("hcur", np.nan))
        self.step = last if np.isfinite(last) and last > 0.0 else None
        self.stats["steps"] += int(stats.get("nsteps", 0))
        self.stats["residual_evaluations"] += int(stats.get("nfevals", 0))
        self.stats["jacobian_evaluations"] += int(stats.get("nlinsetups", 0))  # IDAS linear-solver setups
        self.stats["integrator_calls"] += 1
        return np.array(out["xf"]).T, np.array(out["zf"]).T


def simulate(
    system: TetheredSystem | Model,
    duration: float,
    initial=None,
    controller: ContinuousController | SampledController | None = None,
    t_eval=None,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    progress: bool = True,
    *,
    inputs=None,
    damped: bool | None = None,
    on_slack: str = "stop",
    chunk: int = 400,
    max_steps: int = 500000,
    seed: int = 0,
    actuators: Sequence[Actuator] | None = None,
) -> SimulationResult:
    """Integrate the full nonlinear model for ``duration`` seconds from t = 0 (module docstring).

    Parameters
    ----------
    system
        The system, or its model (a model is reused with everything it has compiled and cached).
    duration
        Simulated time [s], finite and positive.
    initial
        None (the system's ``[initial]`` conditions over the stationkeeping equilibrium), a mapping
        of coordinate names to absolute values [rad, m; ``*_dot``: rad/s, m/s] (missing coordinates
        start at equilibrium), an InitialConditions, or a full state x = [q; qdot] in model order.
    controller
        A ContinuousController (integrated inside the DAE) or a SampledController (zero-order hold),
        e.g. from ``tethercontrol.controllers``; it sets the inputs it names (``controller.input_names``).
        One designed on a model with other states (``controller.state_names``) is refused. What a
        sampled controller reports (``take_events``, e.g. an MPC's LQR fallback) joins ``events``.
    t_eval
        Output times [s]: finite, strictly increasing, in [0, ``duration``] (t = 0 is added when
        missing); default: 4001 equally spaced.
    rtol, atol
        IDAS relative and absolute tolerances, finite and > 0.
    progress
        Show a progress bar (tqdm).
    inputs
        Constant open-loop inputs, absolute [N]: a full array in ``model.input_names`` order, or a
        mapping by input name whose missing inputs keep their nominal value; default: the
        equilibrium's nominal reel tensions and zero thrust. A controller overrides the inputs it names.
    damped
        Structural damping on or off (True or False); None: on when the system has a damping ratio.
    on_slack
        When a tether's tension goes negative: "stop" (return the result up to then, status
        "slack"), "warn" (continue) or "raise" (SlackTetherError).
    chunk
        Output times per integrator call (the slack check runs after each call), an integer >= 1.
    max_steps
        Integrator steps allowed per call, an integer >= 1.
    seed
        Seed of the sensor noise a ``MeasuredController`` is given (an integer >= 0): the same seed,
        the same readings.
    actuators
        ``tc.Actuator`` lags (and rate, acceleration limits) between the commands and the forces the
        plant sees, at most one per input (``sim/actuation.py``); latencies and impulse bits need a
        sampled controller. The result's ``inputs`` are the forces, its ``command_<input>`` signals
        the commands as the actuators receive them (quantized, delayed). Default (None): the system's
        declared ``actuators``; ``()``: none.

    Returns
    -------
    SimulationResult
        The time histories at the output times [SI, orbital frame].

    Raises
    ------
    InputError
        An argument is not what is documented here, checked before any work: it names the argument
        (``duration``, ``t_eval``, ``initial``, ``controller``, ...).
    SimulationError
        The integrator failed; ``error.result`` holds what was computed up to then.
    SystemDefinitionError
        The system's stationkeeping equilibrium has a point below the surface (with the centre of mass
        at perigee on an elliptic orbit).
    """
    duration, rtol, atol = (checks.positive_number(v, k) for v, k in ((duration, "duration"), (rtol, "rtol"), (atol, "atol")))
    checks.boolean(progress, "progress")
    damped = checks.boolean(damped, "damped", allow_none=True)
    checks.one_of(on_slack, "on_slack", ("stop", "warn", "raise"))
    chunk, max_steps = checks.integer(chunk, "chunk", 1), checks.integer(max_steps, "max_steps", 1)
    seed = checks.integer(seed, "seed", 0)
    outputs = _output_times(duration, t_eval)
    model = model_of(system)
    system = model.system
    actuators = checked_actuators(system.actuators if actuators is None else actuators, model.input_names, "model")
    check_controller(model, controller)
    check_latencies(controller, duration)
    setup = _setup(model, initial, inputs, damped)
    continuous = controller if isinstance(controller, ContinuousController) else None
    sampled = controller if isinstance(controller, SampledController) else None
    if sampled is not None:
        sampled.take_events()  # what an earlier run left
    dae = _dae_function(model, continuous, actuators)
    sampled_rows = list(controlled_rows(model, sampled))
    integ = Integrator(model, dae, setup, rtol, atol, max_steps)
    breaks = [b for t in system.tethers if t.profile is not None for b in t.profile.breakpoints(t.length)]
    samples = _sample_times(duration, sampled)
    readings = (
        Readings(model, sampled.sensors, seed, setup.damping, sampled.sample_time)
        if isinstance(sampled, MeasuredController)
        else None
    )
    reading_times = set(readings.instants(samples)) if readings is not None else set()
    delivery = Delivery(model, actuators, controller, sampled_rows, samples, setup.inputs)  # latencies, impulse bits
    arrivals = delivery.instants(duration)
    boundaries = _segment_boundaries(outputs, duration, samples, chunk, [*breaks, *reading_times, *arrivals])
    sample_set = set(samples)
    jumps = sample_set | set(breaks) | arrivals  # where an input or a length law's acceleration may jump

    start = time.perf_counter()
    x = np.concatenate([setup.x0, setup.inputs[list(dae.lagged)], np.zeros(len(dae.limited))])  # actuators at rest
    u_held = u_plant = setup.inputs.copy()  # the controller's held inputs, and what the actuators receive
    plant = slice(0, 2 * model.n_q)  # x = [q; v] of the plant, before the actuators' forces
    record = Recorder(model, integ, readings, len(outputs))

    def sample(t: float) -> None:
        """Read the sensors due at ``t`` (under the inputs held until then), then, at a sample time,
        the controller's new inputs, and what arrives at the actuators then."""
        nonlocal u_held, u_plant
        if t in reading_times:
            readings.read(t, x[plant], integ.applied(x, t, u_plant))  # type: ignore[union-attr]
        if t in sample_set:
            u_held = setup.inputs.copy()
            u_held[sampled_rows] = checked_input(sampled, t, x[plant], readings.at_sample(t) if readings else None)  # type: ignore[arg-type]
            record.estimated(t, sampled)
            delivery.issue(t, u_held)
        u_plant = delivery.at(t, u_held)

    sample(0.0)
    z = integ.consistent_z(0.0, x, u_plant)
    record.add([0.0], x[None, :], z[None, :], u_plant)
    guards = run_guards(record, on_slack)

    def partial(status: str, message: str) -> SimulationResult:
        return record.result(system, status, message, integ.stats, start)

    status, message = "completed", ""
    from tqdm.auto import tqdm  # loaded on first use (0.1 s)

    bar = tqdm(total=duration, unit="s", desc=system.name, delay=2.0, disable=not progress, leave=False)
    try:
        for t_a, t_b in zip(boundaries[:-1], boundaries[1:], strict=False):
            if t_a > 0.0:
                sample(t_a)
            # Restart consistently: the held input or a length law's acceleration may jump here.
            z = integ.consistent_z(t_a, x, u_plant)
            times = np.concatenate([outputs[(outputs > t_a) & (outputs < t_b)], [t_b]])
            try:
                xs, zs = integ.run(t_a, times, x, z, u_plant, keep_step=t_a not in jumps)
            except RuntimeError as exc:
                status, message = (
                    "failed",
                    f"integrator failed between t = {t_a:.6g} s and {t_b:.6g} s: {str(exc).splitlines()[-1]}",
                )
                break
            stop = record_chunk(guards, integ, record, (t_a, x, z), (times, xs, zs), u_plant, partial)
            if stop is not None:
                status, message = stop
                break
            x, z = xs[-1], zs[-1]
            bar.update(t_b - t_a)
    finally:
        bar.close()
    record.events = sorted([*record.events, *controller_events(sampled)])
    result = record.result(system, status, message, integ.stats, start, outputs)
    if status == "failed":
        raise SimulationError(f"{system.name}: {message}; the partial result reaches t = {result.t[-1]:.6g} s", result)
    return result


def _sample_times(duration: float, sampled: SampledController | None) -> np.ndarray:
    """The times [s] a sampled controller acts: 0, T, 2T, ... before ``duration``."""
    return np.arange(0.0, duration, sampled.sample_time) if sampled is not None else np.zeros(0)


def _segment_boundaries(outputs: np.ndarray, duration: float, samples: np.ndarray, chunk: int, breaks=()) -> np.ndarray:
    """Integrator restart times: output chunks (or, under a sampled controller, its samples and its
    sensors' reading times), and the breakpoints of length laws, where a rate or acceleration jumps
    and BDF must not step across."""
    inner = [b for b in breaks if 0.0 < b < duration]
    base = samples if samples.size else outputs[::chunk]
    return np.unique(np.concatenate([base, [duration], inner]))
