"""The transcription of a kinematic OCP (shared by optimal deployment and optimal transfer): one
coordinate (a deployed tether's length, a crawler's distance) driven by a piecewise-constant
acceleration on ``intervals`` control intervals, single shooting through CVODES, IPOPT with a
full-memory L-BFGS and reverse-mode (adjoint) derivatives. :class:`OcpOptions` holds how it is
transcribed and solved, :class:`OcpSettings` the objective weights and limits, :func:`solve_ocp`
builds and solves it. Constraints and objective: docs/tutorials/optimal-deployment.md, "The problem
solved"; the measurements behind the choices: docs/decisions.md.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol.controllers.limits import Limits, merged_weights
from tethercontrol.errors import InputError
from tethercontrol.planning.ocp_model import FLEXIBLE_TOLERANCE, REDUCED_TOLERANCE, OcpModel
from tethercontrol.planning.solution import DeploymentSolution

LIBRATION_SCALE = 0.01  # rad: the objective's unit of libration amplitude


KS_SHARPNESS = 400.0  # smooth-minimum sharpness per tension scale: margin <= 1.2 % of it at 113 samples


OBJECTIVE_WEIGHTS = {"terminal_libration": 1.0, "integrated_libration": 0.0, "effort": 1e-4, "final_time": 0.0}


@dataclass(frozen=True)
class OcpSettings:
    """The objective weights and limits of a kinematic OCP (module docstring), checked."""

    objective: dict[str, float]
    tension_floor: float | None
    rate_limit: float
    acceleration_limit: float

    @classmethod
    def of(cls, family: str, weights: Mapping[str, float] | None, limits: Limits | None, delta: float, duration: float):
        """From a family's ``weights`` and ``limits`` for a change ``delta`` [m] in ``duration`` [s]
        (the default rate and acceleration limits of the module docstring)."""
        objective = merged_weights(OBJECTIVE_WEIGHTS, weights)
        if not any(objective.values()):
            raise ValueError("weights: every objective weight is zero")
        limits = Limits() if limits is None else limits
        limits.check(family, ("tension_window", "reel_rate", "reel_acceleration"))
        floor, ceiling = limits.tension_window
        if ceiling is not None:
            raise ValueError(f"limits.tension_window: {family} holds a floor only; give (floor, None)")
        rate = 2.0 * abs(delta) / duration if limits.reel_rate is None else limits.reel_rate
        acceleration = 4.0 * math.pi * abs(delta) / duration**2 if limits.reel_acceleration is None else limits.reel_acceleration
        return cls(objective, floor, rate, acceleration)


def solve_ocp(
    ocp: OcpModel,
    origin: float,
    target: float,
    duration: float,
    settings: OcpSettings,
    options: OcpOptions,
    acceptable: Mapping[str, float] | None = None,
) -> tuple[dict, np.ndarray]:
    """Solve the OCP of ``ocp`` (module docstring) taking its kinematic coordinate (a deployed
    tether's length, a crawler's distance) from ``origin`` to ``target`` [m] at rest.

    Returns
    -------
    dict, numpy.ndarray
        The fields of a :class:`DeploymentSolution` but ``solve_time``, and the predicted drive
        forces of ``ocp``'s crawlers [N] (rows: the tension samples, columns ``ocp.drive_names``).

    ``acceptable`` overrides IPOPT's acceptable-level termination options (``acceptable_tol``, ...).
    """
    delta = target - origin
    objective, tension_floor = settings.objective, settings.tension_floor
    lower_time, upper_time = (
        (options.time_bounds or (0.5 * duration, duration)) if options.free_final_time else (duration, duration)
    )
    n, omega = ocp.n, ocp.system.orbit.mean_motion
    start = ocp.equilibrium.state.copy()
    flow = ocp.flow(options.samples, FLEXIBLE_TOLERANCE if ocp.flexible else REDUCED_TOLERANCE)
    n_tensions = len(ocp.tension_names)

    opti = ca.Opti()
    accel = opti.variable(1, options.intervals)
    total = opti.variable() if options.free_final_time else ca.MX(duration)
    h = total / options.intervals
    length, rate = ca.MX(origin), ca.MX(0.0)
    lengths, rates = [length], [rate]
    for k in range(options.intervals):  # l and l' are polynomial in the controls: no integration needed
        lengths.append(lengths[-1] + rates[-1] * h + 0.5 * accel[k] * h**2)
        rates.append(rates[-1] + accel[k] * h)
    state, x_samples, output_samples = ca.MX(start), [ca.MX(start)], []
    offsets = ca.DM(np.arange(1, options.samples + 1) / options.samples).T
    for k in range(options.intervals):  # single shooting through CVODES (exact adjoint sensitivities)
        output_samples.append(ocp.outputs(state, accel[k], k * h))  # right limit at the knot
        out = flow(x0=state, p=ca.vertcat(accel[k], h, k * h))["xf"]
        x_samples.append(out)
        output_samples.append(ocp.outputs.map(options.samples)(out, accel[k], (k + offsets) * h))
        state = out[:, -1]
    # Reported samples: t = 0, then the end of every 1/samples of an interval (left limits at knots);
    # the floor also holds the right limits at the knots, where a jump in l'' changes the tension.
    states = ca.horzcat(*x_samples)
    reported = [0] + [k * (options.samples + 1) + i for k in range(options.intervals) for i in range(1, options.samples + 1)]
    all_outputs = ca.horzcat(*output_samples)
    all_tensions = all_outputs[:n_tensions, :]
    outputs = all_outputs[:, reported]

    opti.subject_to(lengths[-1] == target)
    opti.subject_to(rates[-1] == 0.0)
    opti.subject_to(opti.bounded(-settings.rate_limit, ca.vertcat(*rates[1:-1]), settings.rate_limit))
    opti.subject_to(opti.bounded(-settings.acceleration_limit, accel, settings.acceleration_limit))
    if tension_floor is not None:
        # One smooth minimum per tether (Kreisselmeier-Steinhauser), so that the floor costs a few
        # adjoints rather than forward sensitivities in every control direction. Conservative:
        # ks >= 0 implies every sample at or above the floor, with a margin of at most
        # log(samples) / KS_SHARPNESS tension scales.
        scale_t = float(np.max(np.abs(ocp.equilibrium.inputs[: ocp.n_reel])))
        margin = (all_tensions - tension_floor) / scale_t
        for row in range(n_tensions):
            opti.subject_to(-ca.logsumexp(-KS_SHARPNESS * margin[row, :].T) / KS_SHARPNESS >= 0)
    if options.free_final_time:
        opti.subject_to(opti.bounded(lower_time, total, upper_time))
    end = states[:, -1]
    velocities = [n + i for i in ocp.angles]
    terminal = (ca.sumsqr(end[ocp.angles]) + ca.sumsqr(end[velocities]) / omega**2) / LIBRATION_SCALE**2
    mean_libration = ca.sumsqr(states[ocp.angles, 1:]) / (options.intervals * options.samples) / LIBRATION_SCALE**2
    effort = ca.sumsqr(accel) / options.intervals * (total**2 / abs(delta)) ** 2
    opti.minimize(
        objective["terminal_libration"] * terminal
        + objective["integrated_libration"] * mean_libration
        + objective["effort"] * effort
        + objective["final_time"] * total / duration
    )
    guess_time = upper_time if options.warm_start is None else float(np.clip(options.warm_start.duration, lower_time, upper_time))
    guess = (
        _eq32_accelerations(delta, guess_time, options.intervals)
        if options.warm_start is None
        else _resample(options.warm_start, options.intervals)
    )
    opti.set_initial(accel, guess)
    if options.free_final_time:
        opti.set_initial(total, guess_time)
    ipopt = {  # "sb": no IPOPT banner (its iteration log, with progress, is what a user reads)
        "print_level": 5 if options.progress else 0, "sb": "yes", "max_iter": options.max_iterations, "tol": 1e-6, "acceptable_tol": 1e-4,
        "acceptable_iter": 5, "hessian_approximation": "limited-memory",
        # A memory as long as the decision vector makes L-BFGS full BFGS here (measured on TECS:
        # 18 iterations and 21 objective evaluations against 39 and 132 with IPOPT's default of 6).
        "limited_memory_max_history": max(6, options.intervals + int(options.free_final_time)),
    } | dict(acceptable or {})  # fmt: skip
    # Reverse mode for every derivative: CVODES adjoints (measured 10x cheaper than the forward
    # sensitivities CasADi would otherwise pick for the constraint Jacobian).
    opti.solver("ipopt", {"print_time": False, "oracle_options": {"ad_weight": 1.0, "ad_weight_sp": 1.0}}, ipopt)
    # Every iterate: IPOPT's filter can step from a better point to a worse one.
    variables, iterates = [accel] + ([total] if options.free_final_time else []), []
    opti.callback(lambda _: iterates.append([ca.DM(opti.debug.value(v)).reshape(v.shape) for v in variables]))
    try:
        value = opti.solve().value
    except RuntimeError:
        value = _best_iterate(opti, variables, iterates)
    final_time = float(value(total))
    x = np.array(value(states)).reshape(2 * n, -1)
    predicted = np.array(value(outputs)).reshape(n_tensions + len(ocp.drive_names), -1).T
    fields = {
        "times": np.linspace(0.0, final_time, options.intervals + 1),
        "length": np.array(value(ca.vertcat(*lengths))).ravel(),  # the exact piecewise quadratic
        "rate": np.array(value(ca.vertcat(*rates))).ravel(),
        "acceleration": np.array(value(accel)).ravel(),
        "states": x[:, :: options.samples].T,
        "state_names": ocp.model.state_names,
        "sample_times": np.linspace(0.0, final_time, options.intervals * options.samples + 1),
        "tensions": predicted[:, :n_tensions],
        "tension_names": ocp.tension_names,
        "status": opti.return_status(),
        "iterations": int(opti.stats().get("iter_count", -1)),
    }
    return fields, predicted[:, n_tensions:]


FEASIBLE = 1e-6  # IPOPT's inf_pr [m, m/s; the floors' smooth minima are in tension scales] of a usable iterate


def _best_iterate(opti: ca.Opti, variables: list[ca.MX], iterates: list[list]):
    """For a solve that stopped short of convergence: ``value(expression)`` at the feasible iterate of
    least objective (``iterates``: the values of ``variables`` at every iteration) (IPOPT's record of every iteration), or at the last one if none is feasible.
    IPOPT's filter line search may accept a step that reduces round-off-level infeasibility while
    raising the objective a hundredfold (measured on the TECS transfer), so the last iterate can be far
    worse than an earlier one."""
    record = opti.debug.stats().get("iterations", {})
    objective, violation = record.get("obj", []), record.get("inf_pr", [])
    feasible = [k for k in range(min(len(iterates), len(objective))) if violation[k] <= FEASIBLE]
    if not feasible:
        return opti.debug.value
    best = iterates[min(feasible, key=objective.__getitem__)]
    return lambda expression: opti.debug.value(expression, [v == x for v, x in zip(variables, best, strict=True)])


# Building the problem costs about 0.9 s per control interval on a 2-core machine (the TECS transfer:
# 70 s at 28 intervals, 146 s at 112, one IPOPT iteration), so 100,000 intervals would build for a day.
MAX_INTERVALS = 500


@dataclass(frozen=True)
class OcpOptions:
    """How a kinematic OCP is transcribed and solved: the options both planners
    (``optimal_deployment``, ``optimal_transfer``) take as keywords, checked here.

    Attributes
    ----------
    intervals
        Control intervals (piecewise-constant acceleration), 2..:data:`MAX_INTERVALS`.
    samples
        Tension samples per interval, >= 1.
    free_final_time
        Let the final time T vary in ``time_bounds``.
    time_bounds
        (lower, upper) of T [s]; default: (duration / 2, duration).
    warm_start
        A previous solution that supplies the initial acceleration profile and final time; default
        Eq. (32).
    flexible
        Optimise on the flexible model (the system's modes and damping); default: the rigid reduced
        model.
    max_iterations
        IPOPT's iteration cap (each planner has its default).
    progress
        Print IPOPT's iteration log.
    """

    intervals: int = 28
    samples: int = 4
    free_final_time: bool = False
    time_bounds: tuple[float, float] | None = None
    warm_start: DeploymentSolution | None = None
    flexible: bool = False
    max_iterations: int = 300
    progress: bool = True

    @classmethod
    def of(cls, planner: str, max_iterations: int, options: Mapping[str, object]) -> OcpOptions:
        """The options a planner was given as keywords (``max_iterations``: its default), an
        InputError naming an unknown one."""
        known = [f.name for f in dataclasses.fields(cls)]
        for key in options:
            if key not in known:
                raise InputError(key, f"is not an option of {planner} (options: {', '.join(known)})")
        return cls(**{"max_iterations": max_iterations, **options})  # type: ignore[arg-type]

    def __post_init__(self) -> None:
        if not 2 <= self.intervals <= MAX_INTERVALS:
            raise InputError(
                "intervals",
                f"must be in 2..{MAX_INTERVALS} (got {self.intervals}): each interval is a shooting segment, built "
                "and integrated at every IPOPT iteration",
            )
        if self.samples < 1:
            raise InputError("samples", f"must be >= 1 (got {self.samples})")
        if self.time_bounds is not None and not 0 < self.time_bounds[0] <= self.time_bounds[1]:
            raise InputError("time_bounds", f"need 0 < lower <= upper (got {self.time_bounds})")
        if self.max_iterations < 0:
            raise InputError("max_iterations", f"must be >= 0 (got {self.max_iterations})")


def check_duration(duration: float) -> None:
    """InputError naming ``duration`` unless it is positive [s]."""
    if not duration > 0:
        raise InputError("duration", f"must be positive (got {duration})")


def _eq32_accelerations(delta: float, duration: float, intervals: int) -> np.ndarray:
    """Eq. (32)'s l'' = (dl/T)(2 pi/T) sin(2 pi t/T) at the interval midpoints."""
    mid = (np.arange(intervals) + 0.5) * duration / intervals
    return delta / duration * 2.0 * math.pi / duration * np.sin(2.0 * math.pi * mid / duration)


def _resample(solution: DeploymentSolution, intervals: int) -> np.ndarray:
    """A solution's piecewise-constant acceleration at the midpoints of ``intervals`` equal intervals."""
    mid = (np.arange(intervals) + 0.5) / intervals * solution.duration
    index = np.minimum(np.searchsorted(solution.times, mid, side="right") - 1, len(solution.acceleration) - 1)
    return solution.acceleration[index]
