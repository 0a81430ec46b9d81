"""Nonlinear simulation of a tethered system: ``tc.simulate(system, duration, ...)``.

Method (chosen by measurement, benchmarks/simulate.py; docs/decisions.md): the equations
M(q,t) q'' = f are integrated as the index-1 DAE  q' = v,  v' = a,  0 = M(q,t) a - f(q,v,u,t)  with
SUNDIALS IDAS (variable-order BDF, the Gear method of the paper) through CasADi (the DAE, compiled
once per structure, and its integrator: ``sim/integration.py``). Writing the DAE instead of the ODE
a = M^-1 f keeps the Jacobian small (no symbolic inverse of M).

The run restarts the integrator at output chunks (doubling in length), controller samples and the
breakpoints of length laws, each time from consistent accelerations; a controller
(``sim/contract.py``) is integrated in the DAE or held between samples; the physical guards and the
result's quantities are in ``sim/recording.py``. A failure becomes one line in :class:`SimulationError`.
"""

from __future__ import annotations

import numbers
import time
from collections import deque
from collections.abc import Mapping, Sequence

import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.equilibrium import reference_equilibrium
from tethercontrol.analysis.linear import damping_coefficient
from tethercontrol.errors import InputError
from tethercontrol.model.distributed_load import DistributedLoad
from tethercontrol.model.plant import Model, model_of
from tethercontrol.model.surface import require_above_surface
from tethercontrol.sim.actuation import Delivery
from tethercontrol.sim.contract import (
    ContinuousController,
    MeasuredController,
    SampledController,
    check_controller,
    check_latencies,
    checked_input,
    controlled_rows,
    controller_events,
)
from tethercontrol.sim.integration import Integrator, Setup, dae_function
from tethercontrol.sim.measurement import Readings
from tethercontrol.sim.recording import Recorder, record_chunk, run_guards
from tethercontrol.sim.result import SimulationError, SimulationResult
from tethercontrol.system.actuator_declarations import Actuator, checked_actuators
from tethercontrol.system.definition import InitialConditions, TetheredSystem

DEFAULT_OUTPUTS = 4001
# IDAS unknowns from which a run takes its first ``chunk`` outputs and then the rest in one call:
# building IDAS's integrator object grows as the square of the unknowns (2.5 s at the 81-body probe's
# 1,200, four times in a 4001-output run; docs/decisions.md). Guards still run after each call, and a
# failed call is retried in calls of ``chunk`` outputs.
ONE_LONG_CALL_FROM = 1000


def _setup(model: Model, initial, inputs, damped: bool | None) -> Setup:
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
    return Setup(x0, u, c)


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


def _output_times(duration: float, t_eval) -> np.ndarray:
    if t_eval is None:
        return np.linspace(0.0, duration, DEFAULT_OUTPUTS)
    times = checks.times(t_eval, "t_eval", 0.0, duration)
    return times if times[0] == 0.0 else np.concatenate([[0.0], times])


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
    load: DistributedLoad | None = None,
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
        Output times of the first integrator call, an integer >= 1; each later call takes twice as
        many (from ``ONE_LONG_CALL_FROM`` IDAS unknowns on, the second takes the rest; the guards,
        such as the slack check, run after each call). A call that fails is retried in calls of
        ``chunk`` outputs, so the failure is located as closely as before.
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
    load
        A distributed force per unit length on the tethers, ``load(r, v, t, tangent, tether)`` of
        CasADi expressions in inertial perifocal axes (``model.distributed_load``), applied as a
        generalised force on the prescribed orbit; its DAE compiles once per load. None: none.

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
    check_controller(model, controller, actuators)
    check_latencies(controller, duration)
    setup = _setup(model, initial, inputs, damped)
    continuous = controller if isinstance(controller, ContinuousController) else None
    sampled = controller if isinstance(controller, SampledController) else None
    if sampled is not None:
        sampled.take_events()  # what an earlier run left
    dae = dae_function(model, continuous, actuators, load)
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
    unknowns = 3 * model.n_q + len(dae.lagged) + len(dae.limited)  # IDAS's: x = [q; v; actuators], z = a
    boundaries = _segment_boundaries(outputs, duration, samples, chunk, [*breaks, *reading_times, *arrivals], unknowns)
    sample_set = set(samples)
    jumps = sample_set | set(breaks) | arrivals  # where an input or a length law's acceleration may jump

    start = time.perf_counter()
    x = np.concatenate([setup.x0, setup.inputs[list(dae.lagged)], np.zeros(len(dae.limited))])  # actuators at rest
    u_held = u_plant = setup.inputs.copy()  # the controller's held inputs, and what the actuators receive
    plant = slice(0, 2 * model.n_q)  # x = [q; v] of the plant, before the actuators' forces
    seen = slice(None) if sampled is not None and sampled.actuators is not None else plant  # what the controller reads
    record = Recorder(model, integ, readings, len(outputs))

    def sample(t: float) -> None:
        """Read the sensors due at ``t`` (under the inputs held until then), then, at a sample time,
        the controller's new inputs, and what arrives at the actuators then."""
        nonlocal u_held, u_plant
        if t in reading_times:
            readings.read(t, x[plant], integ.applied(x, t, u_plant))  # type: ignore[union-attr]
        if t in sample_set:
            u_held = setup.inputs.copy()
            u_held[sampled_rows] = checked_input(sampled, t, x[seen], readings.at_sample(t) if readings else None)  # type: ignore[arg-type]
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
    pending, t_a = deque(boundaries[1:]), 0.0
    try:
        while pending:
            t_b = pending.popleft()
            # Restart consistently: the held input or a length law's acceleration may jump here.
            z = integ.consistent_z(t_a, x, u_plant)
            times = np.concatenate([outputs[(outputs > t_a) & (outputs < t_b)], [t_b]])
            try:
                xs, zs = integ.run(t_a, times, x, z, u_plant, keep_step=t_a not in jumps)
            except RuntimeError as exc:
                finer = _finer(outputs, t_a, t_b, chunk) if sampled is None else []
                if len(finer) > 1:  # a long call failed: retried in calls of ``chunk`` outputs, as located before
                    pending.extendleft(reversed(finer))
                    continue
                status, message = (
                    "failed",
                    f"integrator failed between t = {t_a:.6g} s and {t_b:.6g} s: {str(exc).splitlines()[-1]}",
                )
                break
            stop = record_chunk(guards, integ, record, (t_a, x, z), (times, xs, zs), u_plant, partial)
            if stop is not None:
                status, message = stop
                break
            bar.update(t_b - t_a)
            x, z, t_a = xs[-1], zs[-1], t_b
            if pending:
                sample(t_a)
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


def _segment_boundaries(
    outputs: np.ndarray, duration: float, samples: np.ndarray, chunk: int, breaks=(), unknowns: int = 0
) -> np.ndarray:
    """Integrator restart times: under a sampled controller its samples (and its sensors' reading
    times), else output chunks of ``chunk``, 2 ``chunk``, 4 ``chunk``, ... outputs (a quiet system
    takes few long calls: each call rebuilds IDAS's integrator and its first Jacobians), or from
    :data:`ONE_LONG_CALL_FROM` IDAS ``unknowns`` on, ``chunk`` outputs and then the rest in one call;
    and the breakpoints of length laws, where a rate or acceleration jumps and BDF must not step across."""
    inner = [b for b in breaks if 0.0 < b < duration]
    if unknowns >= ONE_LONG_CALL_FROM:
        starts = [i for i in (0, chunk) if i < len(outputs)]
    else:
        starts = [i for i in (chunk * (2**k - 1) for k in range(64)) if i < len(outputs)]
    base = samples if samples.size else outputs[starts]
    return np.unique(np.concatenate([base, [duration], inner]))


def _finer(outputs: np.ndarray, t_a: float, t_b: float, chunk: int) -> list[float]:
    """The ends of calls of ``chunk`` outputs over (t_a, t_b]: where a long call that failed is
    retried, so that a guard crossed before the failure is still found and the failure is located as
    a run of ``chunk`` outputs a call would locate it."""
    inside = outputs[(outputs > t_a) & (outputs < t_b)]
    return [*inside[chunk - 1 :: chunk], t_b]
