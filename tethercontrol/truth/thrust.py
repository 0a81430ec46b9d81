"""Thrust on the bead model, constant or from a sampled controller in the design model's coordinates.

Inputs are the design model's thrust inputs by name, ``thrust_i_x|y|z`` [N]: a force on body i with
components along the orbital frame's axes (x radial, y along-track, z orbit normal; docs/model.md).
In the bead model that frame is the one of the nodes' centre of mass (``frames.orbital_frame``: X along
R_c, Z along R_c x V_c), evaluated from the state at every right-hand side, and the force acts on body
i's node in the inertial frame: m a += F_x X + F_y Y + F_z Z. Unlike the design model (whose centre of
mass follows a prescribed orbit) the net thrust also moves the centre of mass: the orbit is propagated.

:func:`simulate_beads_controlled` integrates the bead model with thrust held constant (``thrust``, a
mapping name -> N) and/or set by a ``SampledController`` (the design model's controller contract): at
every sample time k T the controller receives t and the design model's state x = [q; q'] computed from
the beads (:func:`design_state.design_state`, the design model's kinematics inverted), and its inputs
are held until the next sample (zero-order hold, as in ``tc.simulate``). A ``MeasuredController``
is given instead the readings of its sensors, taken on the beads (``sensing.py``) with their noise,
bias, period and latency exactly as ``tc.simulate`` takes them (``sim.measurement.Readings``, the same
seed giving the same noise); the result then has ``measured_<sensor>`` and, where it keeps one, its
``estimate_<state>`` and ``estimation_error_<state>``: the estimate minus the beads' design state at
the sample it is for, held to the outputs. Inputs the controller does
not set keep their ``thrust`` value (0 by default, the design model's nominal thrust). A system with
reeled tethers runs its chain of ``reeled_run`` (``reeled_plant.ReeledPlant``), and a controller there may set
the reel tensions ``tension_j`` too. Thruster
``actuators`` sit between the commands and the forces as in ``tc.simulate`` (``actuator_law``: the
element solved exactly, piece by piece; latencies and impulse bits through ``sim.actuation.Delivery``). A distributed
``load`` on the tethers (``loads.py``) acts with the thrust in the same right-hand side.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from tethercontrol import checks
from tethercontrol.errors import InputError, SolverError
from tethercontrol.model.plant import Model, model_of
from tethercontrol.sim.actuation import Delivery
from tethercontrol.sim.contract import MeasuredController, SampledController, check_controller, checked_input
from tethercontrol.sim.measurement import Readings
from tethercontrol.sim.recording import latest_at, reading_signals
from tethercontrol.sim.result import SimulationError
from tethercontrol.system.actuator_declarations import Actuator, checked_actuators
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.truth.actuator_law import LAW_PARAMETERS, ActuatorLaws, law_expression
from tethercontrol.truth.chain import BeadChain
from tethercontrol.truth.design_state import design_state
from tethercontrol.truth.dynamics import ChainSymbols, ode_function, thrust_forces
from tethercontrol.truth.integration import RightHandSide, Run, integrate
from tethercontrol.truth.loads import DistributedLoad, applied_forces, check_finite_start, digest
from tethercontrol.truth.reeled_plant import ReeledPlant
from tethercontrol.truth.reeling import has_reels
from tethercontrol.truth.result import BeadResult
from tethercontrol.truth.sensing import bead_outputs
from tethercontrol.truth.simulate import _output_times, _result, prepared_run
from tethercontrol.truth.slack import fold_margins

AXES = "xyz"


def thrust_names(system: TetheredSystem) -> tuple[str, ...]:
    """``thrust_i_x|y|z`` for every body i (1-based), in the order of the thrust vector."""
    return tuple(f"thrust_{i}_{axis}" for i in range(1, system.n_bodies + 1) for axis in AXES)


@functools.cache
def thrust_function(n_nodes: int, body_nodes: tuple[int, ...], air_points: int = 0) -> ca.Function:
    """``ode(t, x, z, p, u)`` as ``dynamics.chain_functions``'s, with the orbital-frame thrust of every
    body appended to p (3 per body, :func:`thrust_names` order). In the inertial frame only (p's w = 0,
    origin 0: the frame of ``simulate_beads``), where the nodes' mean velocity is the inertial V_c."""
    sym = ChainSymbols(n_nodes, air_points)
    thrust = ca.SX.sym("thrust", 3 * len(body_nodes))
    return ode_function("tc_beads_thrust", sym, sym.acceleration(thrust_forces(sym, body_nodes, thrust)), extra=thrust)


def _thrust_right_hand_side(chain: BeadChain, load: DistributedLoad | None = None, lagged: bool = False) -> RightHandSide:
    """The thrust right-hand side of ``chain``, with a distributed ``load`` on its tethers if given
    (``loads.py``) and, ``lagged``, the thrust a function of time through the actuators' laws
    (``actuator_law``, LAW_PARAMETERS per input appended to p instead of the thrust); compiled once
    per the function's serialised form."""
    body_nodes = tuple(int(k) for k in chain.body_nodes)
    perturbed = ("perturbed", chain.air_points) if chain.air_points else ()
    if load is None and not lagged:
        build = functools.partial(thrust_function, chain.n_nodes, body_nodes, chain.air_points)
        return RightHandSide("tc_beads_thrust", ("beads_thrust", chain.n_nodes, body_nodes) + perturbed, build)
    sym = ChainSymbols(chain.n_nodes, chain.air_points)
    if lagged:
        extra = ca.SX.sym("law", LAW_PARAMETERS * 3 * len(body_nodes))
        thrust = law_expression(sym.t, extra)
    else:
        extra = thrust = ca.SX.sym("thrust", 3 * len(body_nodes))
    applied = applied_forces(sym, chain, thrust, load)
    name = "tc_beads_thrust" + ("_lagged" if lagged else "") + ("_loaded" if load is not None else "")
    function = ode_function(name, sym, sym.acceleration(applied), extra=extra)
    key = (name[3:], chain.n_nodes, body_nodes, digest(function)) + perturbed
    return RightHandSide(name, key, lambda: function)


def _thrust_vector(model: Model, thrust: Mapping[str, float] | None, nominal: np.ndarray | None = None) -> np.ndarray:
    """The held inputs [N] in the model's order: ``nominal`` (default 0; a reeled chain's reel
    tensions at the equilibrium) with the given ``thrust`` values."""
    names = thrust_names(model.system)
    vector = np.zeros(len(model.input_names)) if nominal is None else np.array(nominal, float)
    for name, value in (thrust or {}).items():
        if name not in names:
            raise InputError("thrust", f"{name!r} is not a thrust input of this system ({names[0]} ... {names[-1]})")
        vector[model.input_names.index(name)] = checks.finite_number(value, f"thrust[{name!r}]")
    return vector


def _controlled(
    model: Model, controller: SampledController | None, actuators: tuple[Actuator, ...] = (), reeled: bool = False
) -> list[int]:
    """Indices in the model's inputs of the controller's (InputError naming ``controller``): thrust,
    and on a reeled chain its reel tensions and crawler drives."""
    if controller is None:
        return []
    if not isinstance(controller, SampledController):
        raise InputError("controller", "the bead model takes a SampledController (zero-order hold), e.g. lqr(..., sample_time=T)")
    names = thrust_names(model.system) + tuple(
        name for name in model.input_names if reeled and name.startswith(("tension_", "drive_"))
    )
    unknown = [name for name in controller.input_names if name not in names]
    if unknown:
        raise InputError("controller", f"sets {unknown[0]!r}: the bead model's inputs are {', '.join(names)}")
    check_controller(model, controller, actuators)  # its states, sample time and sensors, as tc.simulate checks them
    return [model.input_names.index(name) for name in controller.input_names]


def _estimation_signals(model: Model, estimates: list, t: np.ndarray) -> dict[str, np.ndarray]:
    """``estimate_<state>`` and ``estimation_error_<state>`` at the output times ``t``, held from each
    sample: the estimate of ``estimates`` (t, estimate, the beads' design state at t) and its error."""
    times, values, truth = zip(*estimates, strict=True)
    latest = latest_at(times, t)
    held, error = np.array(values)[latest], (np.array(values) - np.array(truth))[latest]
    signals = {}
    for k, name in enumerate(model.state_names):
        signals[f"estimate_{name}"], signals[f"estimation_error_{name}"] = held[:, k], error[:, k]
    return signals


def simulate_beads_controlled(
    system: TetheredSystem | Model,
    duration: float,
    beads=20,
    initial=None,
    *,
    thrust: Mapping[str, float] | None = None,
    controller: SampledController | None = None,
    load: DistributedLoad | None = None,
    t_eval=None,
    damped: bool | None = None,
    method: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int = 10**8,
    seed: int = 0,
    actuators: Sequence[Actuator] = (),
) -> BeadResult:
    """``simulate_beads`` with thrust inputs (module docstring): the same arguments, plus ``thrust``
    (constant inputs by name [N]), ``controller`` (a ``SampledController`` on the design model's
    state, or a ``MeasuredController`` given the beads' readings), ``load`` (a distributed load on
    the tethers, as ``simulate_beads``'s), ``seed`` (of a measured controller's sensor noise, as
    ``tc.simulate``'s) and ``actuators`` (``tc.Actuator`` on thrust inputs, module docstring). The
    result's ``inputs`` hold every thrust input's force at the output times, ``input_names`` their
    names, ``command_<input>`` what each actuator received; snap peaks are the sampled ones (not
    refined between outputs).

    Raises
    ------
    InputError
        As ``simulate_beads``; ``thrust`` (a name that is not a thrust input, a value not finite),
        ``controller`` (not a SampledController, inputs other than thrust, designed on another model),
        ``controller.sample_time``, ``controller.sensors`` (as ``tc.simulate``; a reel's, which the
        beads lack), ``load`` (as ``simulate_beads``), ``seed``, ``actuators[k].*`` (as
        ``tc.simulate``).
    """
    seed = checks.integer(seed, "seed", 0)
    model = model_of(system)
    reeled = (
        ReeledPlant(model, duration, beads, initial, damped, {"method": method, "rtol": rtol, "atol": atol, "load": load})
        if has_reels(model.system)
        else None
    )
    prepared = prepared_run(model, duration, beads, initial, damped, t_eval) if reeled is None else None
    chain, x = (prepared.chain, prepared.x) if reeled is None else (reeled.reeled.as_chain(), reeled.x)
    outputs = _output_times(duration, t_eval)
    system, n = model.system, model.n_q
    held = _thrust_vector(model, thrust, reeled.setup.inputs if reeled is not None else None)
    nominal = held.copy()  # what an input no controller sets is held at
    actuators = checked_actuators(actuators, model.input_names, "model")
    rows = _controlled(model, controller, actuators, reeled is not None)
    lags = ActuatorLaws(actuators, model.input_names, held) if actuators else None
    damping = prepared.damping if reeled is None else 0.0
    if reeled is None:
        base = chain.parameters(damping, perturbed=bool(chain.air_points))
        integration = prepared.integration(method, rtol, atol)
        right_hand_side = _thrust_right_hand_side(chain, load, lagged=lags is not None)
        if load is not None:
            first = held if lags is None else lags.plan(0.0, duration, held)[0][2]
            check_finite_start(right_hand_side.build(), x, np.concatenate([base, first]))
    samples = np.arange(0.0, duration, controller.sample_time) if controller is not None else np.zeros(1)
    measured = isinstance(controller, MeasuredController)
    readings = (
        Readings(model, controller.sensors, seed, damping, controller.sample_time,
                 output=bead_outputs(chain, controller.sensors, damping, reeled=reeled,
                                     input_names=model.input_names, load=load))
        if measured else None
    )  # fmt: skip
    reading_times = set(readings.instants(samples)) if readings is not None else set()
    delivery = Delivery(model, actuators, controller, rows, samples if controller is not None else [], held)
    edges = np.unique(np.concatenate([samples, list(reading_times), list(delivery.instants(duration)), [duration]]))
    sample_set, estimates = set(samples), []
    states, times, forces, commands = [x], [0.0], [], []
    least = np.full((len(outputs) - 1, chain.n_segments), np.inf)  # each output interval's least slack margin
    stats = {"steps": 0, "residual_evaluations": 0, "integrator_calls": 0, "wall_time": 0.0}
    # the design model's start fits the beads' first state (a crawler's system has no equilibrium to start from)
    status, message, guess = "completed", "", None if reeled is None else reeled.setup.x0[:n]
    nodes, acting = chain.n_nodes, held  # acting: the forces on the plant up to the edge (a reel holds them)
    for start, end in zip(edges[:-1], edges[1:], strict=True):
        start = float(start)
        if start in reading_times:
            readings.read(start, x, acting)  # type: ignore[union-attr]
        if rows and start in sample_set:
            # the design model's state of the beads: what a state controller reads, and the truth a
            # measured one's estimate is compared with
            try:
                design = (
                    design_state(model, chain, x[: 3 * nodes].reshape(nodes, 3), x[3 * nodes :].reshape(nodes, 3), guess)
                    if reeled is None
                    else reeled.design(x, start, acting, guess)
                )
            except SolverError as exc:  # the beads have left what the design model's shapes can fit
                status, message = "failed", f"at t = {start:.6g} s the design model's state of the beads: {exc}"
                break
            guess = design[:n]
            seen = design if controller.actuators is None else np.concatenate([design, lags.state()])  # type: ignore[union-attr]
            held = held.copy()
            held[rows] = checked_input(controller, start, seen, readings.at_sample(start) if measured else None)  # type: ignore[union-attr]
            estimate = controller.state_estimate() if measured else None
            if estimate is not None:
                estimates.append((start, np.asarray(estimate, float).ravel(), design))
            delivery.issue(start, held)
        command = delivery.at(start, held)  # what the actuators receive from now on
        if not forces:  # at t = 0: the actuators at rest, the others as commanded
            forces.append(command if lags is None else np.where(lags.lagged, lags.forces, command))
            commands.append(command)
        inside = outputs[(outputs > start) & (outputs < end)]
        grid = np.concatenate([[start], inside, [end]])
        kept = grid[1:][np.isin(grid[1:], outputs)]
        # an actuator's force changes its closed form where a clip engages or lets go: a cut each
        for t_a, t_b, given in [(start, end, command)] if lags is None else lags.plan(start, end, command):
            cut = np.concatenate([[t_a], grid[(grid > t_a) & (grid < t_b)], [t_b]])
            if reeled is not None:  # its own record keeps the states
                x, message = reeled.advance(x, cut, given, set(kept.tolist()), lags)
            else:
                run = integrate(chain, x, cut, np.concatenate([base, given]), **integration,
                                chunk=len(cut), max_steps=max_steps, right_hand_side=right_hand_side)  # fmt: skip
                for key in stats:
                    stats[key] += run.stats[key]
                fold_margins(least, outputs, run.times, run.least_strain)
                states += list(run.states[1:][np.isin(run.times[1:], outputs)])
                times += list(run.times[1:][np.isin(run.times[1:], outputs)])
                x, message = run.states[-1], run.message if run.status == "failed" else ""
            if message:
                break
        forces += [command] * len(kept) if lags is None else list(lags.at(kept))
        commands += [command] * len(kept)
        if lags is not None:
            lags.advance(end)
        acting = command if lags is None else np.where(lags.lagged, lags.forces, command)
        if message:
            status = "failed"
            break
    if reeled is None:
        run = Run(np.array(times), np.array(states), status, message, stats, least[: len(times) - 1])
        result = _result(chain, run, base, refine=False)
    else:
        result = reeled.result(message)
    result.inputs = np.array((forces or [held])[: len(result.t)])
    result.input_names = model.input_names
    for a in actuators:  # what each lagged thruster was commanded, as it received it
        result.signals[f"command_{a.input}"] = np.array(commands)[:, model.input_names.index(a.input)]
    result.nominal_inputs = nominal
    if readings is not None:
        result.signals.update(reading_signals(readings, result.t))
    if estimates:
        result.signals.update(_estimation_signals(model, estimates, result.t))
    if status == "failed":
        raise SimulationError(f"{system.name} (beads): {message}", result)
    return result
