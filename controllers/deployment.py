"""Optimal deployment-rate profiles: a CasADi/IPOPT optimal-control problem on the model's own
expressions, replayed in the full flexible model as a tabulated profile.

Problem (``optimize_deployment``): tether j's unstretched length is driven kinematically, l'' = a(t)
with a piecewise constant on ``intervals`` control intervals; every other coordinate follows Eq. (26)
of the reduced model: rigid tethers (mode counts 0), every tether length a coordinate, held by
l'' = 0 except tether j's. The rows of M q'' = f without the length rows give the other
accelerations, q_r'' = M_rr^-1 (f_r - M_rl l''), and the length rows give each reel force
u = f_l - M_l q'': the tension where each tether leaves its deployer, bounded below by
``tension_floor``. A rigid tether has no strain, so the tension at its far end is not part of this
model; the nonlinear replay in the flexible model checks both ends (``deployment_replays``).

Transcription: single shooting, each control interval integrated by CVODES in normalised time (so the
final time can be a variable); IPOPT with L-BFGS; derivatives in reverse mode (CVODES adjoints).
Chosen by measurement on TECS (``benchmarks/ocp.py`` and docs/validation.md):

* one 200 s interval: 18 ms to integrate, 84 ms for an adjoint gradient, 1.18 s for the forward
  sensitivities in all 19 directions; so every integrated quantity in a constraint costs adjoints,
  and the tension floor enters as one smooth minimum per tether (Kreisselmeier-Steinhauser),
  conservative: ks >= 0 implies every sample is at or above the floor;
* direct collocation (Radau, 112 subintervals, exact Hessian): 2.1 s per constraint Jacobian and 6.5 s
  per Hessian in CasADi's MX AD, and 0.5 GB of generated C code; a first multiple-shooting/RK4
  version ran out of memory with exact Hessians;
* the flexible model (mode counts 1, 16 coordinates): 0.66 s to integrate one interval and 159 s for
  its forward sensitivities, so no flexible OCP is offered: the reduced model's profile is replayed
  in the flexible model instead.

Length and rate are polynomial in the controls, so their limits need no integration. Constraints:
start at rest at the stationkeeping equilibrium of the initial length; end at ``final_length`` with
l' = 0; |l'| <= ``rate_limit`` at the knots (where a piecewise-linear rate peaks); |a| <=
``acceleration_limit``; reel tensions >= ``tension_floor`` at ``samples`` points per interval.
Objective (:class:`Objective`, weighted, scale-free): the libration energy left at the end,
sum_j (theta_j^2 + phi_j^2 + (theta_j'^2 + phi_j'^2)/Omega^2) / (0.01 rad)^2; the time average of
sum_j (theta_j^2 + phi_j^2) / (0.01 rad)^2; effort, the mean of (a T^2/dl)^2; the final time
T/``duration``. With ``free_final_time`` T is a variable in ``time_bounds`` (default
[``duration``/2, ``duration``]).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

import tethercontrol as tc
from tethercontrol.profiles import TabulatedProfile

LIBRATION_SCALE = 0.01  # rad: the objective's unit of libration amplitude
KS_SHARPNESS = 400.0  # smooth-minimum sharpness per tension scale: margin <= 1.2 % of it at 113 samples
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class DeploymentError(RuntimeError):
    """IPOPT did not solve the problem; ``last`` holds the last iterate as a DeploymentSolution."""

    def __init__(self, message: str, last: DeploymentSolution):
        super().__init__(message)
        self.last = last


@dataclass(frozen=True)
class Objective:
    """Weights of the objective terms (module docstring). Each term is O(1) for a deployment that
    leaves 0.01 rad of libration, so the weights compare directly."""

    terminal_libration: float = 1.0
    integrated_libration: float = 0.0
    effort: float = 1e-4
    final_time: float = 0.0

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"objective.{field.name}: must be a finite weight >= 0 (got {value})")
        if not any(dataclasses.astuple(self)):
            raise ValueError("objective: every weight is zero")


@dataclass
class DeploymentSolution:
    """The optimal profile and the OCP model's prediction.

    ``times`` [s] are the control knots; ``length`` [m] and ``rate`` [m/s] at the knots,
    ``acceleration`` [m/s^2] per interval. ``states`` (rows: knots, columns ``state_names``) is the
    OCP model's predicted trajectory; ``sample_times`` [s] and ``tensions`` [N] (rows: samples,
    columns ``tension_names``) its predicted reel tensions. IPOPT ``status``,
    ``iterations`` and wall ``solve_time`` [s] (build included) describe the solve.
    """

    times: np.ndarray
    length: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    states: np.ndarray
    state_names: tuple[str, ...]
    sample_times: np.ndarray
    tensions: np.ndarray
    tension_names: tuple[str, ...]
    status: str
    iterations: int
    solve_time: float

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def profile(self, samples_per_interval: int = 1) -> TabulatedProfile:
        """The optimal l(t) as a tabulated profile (C2 spline through the exact piecewise quadratic)."""
        times, lengths = [self.times[0]], [self.length[0]]
        for k in range(len(self.times) - 1):
            for i in range(1, samples_per_interval + 1):
                tau = (self.times[k + 1] - self.times[k]) * i / samples_per_interval
                times.append(self.times[k] + tau)
                lengths.append(self.length[k] + self.rate[k] * tau + 0.5 * self.acceleration[k] * tau**2)
        return TabulatedProfile(tuple(times), tuple(lengths), "optimize_deployment")

    def predicted(self, name: str) -> np.ndarray:
        """One predicted state at the knots, by name (e.g. ``theta_2``, ``length_2_dot``)."""
        return self.states[:, self.state_names.index(name)]

    def knot_tensions(self) -> np.ndarray:
        """Predicted tensions at the knots (rows; columns ``tension_names``) [N]."""
        per = (len(self.sample_times) - 1) // (len(self.times) - 1)
        return self.tensions[::per]


def reduced_system(system: tc.TetheredSystem) -> tc.TetheredSystem:
    """The OCP's reduced model: rigid tethers (mode counts 0), every length a coordinate, no damping."""
    tethers = tuple(
        dataclasses.replace(spec, modes=tc.Modes(0, 0, 0), length_control="tension", profile=None) for spec in system.tethers
    )
    return dataclasses.replace(system, tethers=tethers, initial=tc.InitialConditions(), structural_damping_ratio=0.0)


class _OcpModel:
    """The reduced model's right-hand side and reel tensions with tether ``tether`` driven."""

    def __init__(self, system: tc.TetheredSystem, tether: int):
        self.system = reduced_system(system)
        self.model = model = tc.Model(self.system)
        self.n, self.n_reel = model.n_q, len(model.tension_tethers)
        self.length_index = [model.coordinates.tethers[j - 1].length for j in model.tension_tethers]
        self.driven = model.tension_tethers.index(tether)
        self.equilibrium = tc.equilibrium(model)
        self.angles = [i for i, name in enumerate(model.names) if name.split("_")[0] in ("theta", "phi")]
        x, a, t = ca.SX.sym("x", 2 * self.n), ca.SX.sym("a"), ca.SX.sym("t")
        q, v = x[: self.n], x[self.n :]
        lengths = self.length_index
        rest = [i for i in range(self.n) if i not in lengths]
        imposed = ca.SX.zeros(self.n_reel)
        imposed[self.driven] = a
        mass = model.mass_matrix(q, t)
        forces = model.forces(q, v, ca.DM.zeros(model.n_u), t, 0.0)
        # Lengths follow the imposed accelerations; the rest, the rows of Eq. (26) without the
        # length rows (SX: CVODES' sensitivities stay cheap); the length rows give the reel forces.
        accel = ca.SX.zeros(self.n)
        accel[lengths] = imposed
        accel[rest] = ca.solve(mass[rest, rest], forces[rest] - ca.mtimes(mass[rest, lengths], imposed))
        reel = forces[lengths] - ca.mtimes(mass[lengths, :], accel)
        self.rhs = ca.Function("rhs", [x, a, t], [ca.vertcat(v, accel)])
        self.tension_names = tuple(f"tension_{j}_{self.system.tethers[j - 1].deployer}" for j in model.tension_tethers)
        self.tension = ca.Function("tension", [x, a, t], [reel])

    def flow(self, samples: int) -> ca.Function:
        """One control interval in normalised time tau in [0, 1]: x' = h rhs(x, a, t0 + tau h),
        parameters (a, h, t0), outputs at tau = 1/samples, ..., 1."""
        x, tau, p = ca.MX.sym("x", 2 * self.n), ca.MX.sym("tau"), ca.MX.sym("p", 3)
        dae = {"x": x, "t": tau, "p": p, "ode": p[1] * self.rhs(x, p[0], p[2] + tau * p[1])}
        grid = [i / samples for i in range(1, samples + 1)]
        return ca.integrator("interval", "cvodes", dae, 0.0, grid, {"abstol": 1e-10, "reltol": 1e-10})


def optimize_deployment(
    system: tc.TetheredSystem,
    tether: int,
    final_length: float,
    duration: float,
    *,
    intervals: int = 28,
    samples: int = 4,
    objective: Objective = Objective(),
    free_final_time: bool = False,
    time_bounds: tuple[float, float] | None = None,
    rate_limit: float | None = None,
    acceleration_limit: float | None = None,
    tension_floor: float | None = None,
    warm_start: DeploymentSolution | None = None,
    max_iterations: int = 300,
    progress: bool = True,
) -> DeploymentSolution:
    """Solve the deployment OCP (module docstring) for tether ``tether`` (1-based) of ``system`` from
    its equilibrium at the tether's current length to ``final_length`` [m] in ``duration`` [s].

    ``rate_limit`` [m/s] defaults to Eq. (32)'s peak, 2 |dl| / T; ``acceleration_limit`` [m/s^2] to
    pi times Eq. (32)'s peak; ``tension_floor`` [N] (None: no floor) applies to every reel tension
    at ``samples`` points per interval. ``warm_start`` (a previous solution, e.g. of a neighbouring
    problem) supplies the initial acceleration profile and final time (default: Eq. 32).
    ``progress`` prints IPOPT's iteration log. Raises :class:`DeploymentError` (with the last
    iterate) when IPOPT fails.
    """
    _check(system, tether, final_length, duration, intervals, samples, tension_floor, time_bounds)
    began = time.perf_counter()
    delta = final_length - system.tethers[tether - 1].length
    rate_limit = 2.0 * abs(delta) / duration if rate_limit is None else rate_limit
    acceleration_limit = 4.0 * math.pi * abs(delta) / duration**2 if acceleration_limit is None else acceleration_limit
    lower_time, upper_time = (time_bounds or (0.5 * duration, duration)) if free_final_time else (duration, duration)
    ocp = _OcpModel(system, tether)
    n, omega = ocp.n, system.orbit.mean_motion
    start = np.concatenate([ocp.equilibrium.vector, np.zeros(n)])
    flow = ocp.flow(samples)

    opti = ca.Opti()
    accel = opti.variable(1, intervals)
    total = opti.variable() if free_final_time else ca.MX(duration)
    h = total / intervals
    length, rate = ca.MX(start[ocp.length_index[ocp.driven]]), ca.MX(0.0)
    lengths, rates = [length], [rate]
    for k in range(intervals):  # l and l' are polynomial in the controls: no integration needed
        lengths.append(lengths[-1] + rates[-1] * h + 0.5 * accel[k] * h**2)
        rates.append(rates[-1] + accel[k] * h)
    sample_states, sample_accel, state = [ca.MX(start)], [accel[0]], ca.MX(start)
    for k in range(intervals):  # single shooting through CVODES (exact adjoint sensitivities)
        out = flow(x0=state, p=ca.vertcat(accel[k], h, k * h))["xf"]
        sample_states.append(out)
        sample_accel += [accel[k]] * samples
        state = out[:, -1]
    states = ca.horzcat(*sample_states)
    sample_times = ca.DM(np.arange(intervals * samples + 1)).T * (h / samples)
    tensions = ocp.tension.map(intervals * samples + 1)(states, ca.horzcat(*sample_accel), sample_times)

    opti.subject_to(lengths[-1] == final_length)
    opti.subject_to(rates[-1] == 0.0)
    opti.subject_to(opti.bounded(-rate_limit, ca.vertcat(*rates[1:-1]), rate_limit))
    opti.subject_to(opti.bounded(-acceleration_limit, accel, acceleration_limit))
    if tension_floor is not None:
        # One smooth minimum per tether (Kreisselmeier-Steinhauser), so that the floor costs a few
        # adjoints rather than forward sensitivities in every control direction. Conservative:
        # ks >= 0 implies every sample at or above the floor, with a margin of at most
        # log(samples) / KS_SHARPNESS tension scales.
        scale_t = float(np.max(np.abs(ocp.equilibrium.inputs[: ocp.n_reel])))
        margin = (tensions - tension_floor) / scale_t
        for row in range(ocp.n_reel):
            opti.subject_to(-ca.logsumexp(-KS_SHARPNESS * margin[row, :].T) / KS_SHARPNESS >= 0)
    if free_final_time:
        opti.subject_to(opti.bounded(lower_time, total, upper_time))
    end = states[:, -1]
    velocities = [n + i for i in ocp.angles]
    terminal = (ca.sumsqr(end[ocp.angles]) + ca.sumsqr(end[velocities]) / omega**2) / LIBRATION_SCALE**2
    mean_libration = ca.sumsqr(states[ocp.angles, 1:]) / (intervals * samples) / LIBRATION_SCALE**2
    effort = ca.sumsqr(accel) / intervals * (total**2 / abs(delta)) ** 2
    opti.minimize(
        objective.terminal_libration * terminal
        + objective.integrated_libration * mean_libration
        + objective.effort * effort
        + objective.final_time * total / duration
    )
    guess_time = upper_time if warm_start is None else float(np.clip(warm_start.duration, lower_time, upper_time))
    guess = _eq32_accelerations(delta, guess_time, intervals) if warm_start is None else _resample(warm_start, intervals)
    opti.set_initial(accel, guess)
    if free_final_time:
        opti.set_initial(total, guess_time)
    ipopt = {
        "print_level": 5 if progress else 0, "max_iter": max_iterations, "tol": 1e-6, "acceptable_tol": 1e-4,
        "acceptable_iter": 5, "hessian_approximation": "limited-memory",
    }  # fmt: skip
    # Reverse mode for every derivative: CVODES adjoints (measured 10x cheaper than the forward
    # sensitivities CasADi would otherwise pick for the constraint Jacobian).
    opti.solver("ipopt", {"print_time": False, "oracle_options": {"ad_weight": 1.0, "ad_weight_sp": 1.0}}, ipopt)
    try:
        value = opti.solve().value
    except RuntimeError:
        value = opti.debug.value
    status, iterations = opti.return_status(), int(opti.stats().get("iter_count", -1))
    final_time = float(value(total))
    x = np.array(value(states)).reshape(2 * n, -1)
    knots = x[:, ::samples]
    solution = DeploymentSolution(
        times=np.linspace(0.0, final_time, intervals + 1),
        length=np.array(value(ca.vertcat(*lengths))).ravel(),  # the exact piecewise quadratic
        rate=np.array(value(ca.vertcat(*rates))).ravel(),
        acceleration=np.array(value(accel)).ravel(),
        states=knots.T,
        state_names=ocp.model.state_names,
        sample_times=np.linspace(0.0, final_time, intervals * samples + 1),
        tensions=np.array(value(tensions)).reshape(len(ocp.tension_names), -1).T,
        tension_names=ocp.tension_names,
        status=status,
        iterations=iterations,
        solve_time=time.perf_counter() - began,
    )
    if status not in SUCCESS:
        raise DeploymentError(f"IPOPT did not converge: {status} after {iterations} iterations", solution)
    return solution


def _check(system, tether, final_length, duration, intervals, samples, tension_floor, time_bounds) -> None:
    if not 1 <= tether <= system.n_tethers:
        raise ValueError(f"tether: must be in 1..{system.n_tethers} (got {tether})")
    if not final_length > 0:
        raise ValueError(f"final_length: must be positive (got {final_length})")
    if final_length == system.tethers[tether - 1].length:
        raise ValueError("final_length: equals the tether's initial length; nothing to deploy")
    if not duration > 0:
        raise ValueError(f"duration: must be positive (got {duration})")
    if intervals < 2 or samples < 1:
        raise ValueError(f"intervals, samples: need intervals >= 2 and samples >= 1 (got {intervals}, {samples})")
    if tension_floor is not None and not math.isfinite(tension_floor):
        raise ValueError(f"tension_floor: must be finite (got {tension_floor})")
    if time_bounds is not None and not 0 < time_bounds[0] <= time_bounds[1]:
        raise ValueError(f"time_bounds: need 0 < lower <= upper (got {time_bounds})")


def _eq32_accelerations(delta: float, duration: float, intervals: int) -> np.ndarray:
    """Eq. (32)'s l'' = (dl/T)(2 pi/T) sin(2 pi t/T) at the interval midpoints."""
    mid = (np.arange(intervals) + 0.5) * duration / intervals
    return delta / duration * 2.0 * math.pi / duration * np.sin(2.0 * math.pi * mid / duration)


def _resample(solution: DeploymentSolution, intervals: int) -> np.ndarray:
    """A solution's piecewise-constant acceleration at the midpoints of ``intervals`` equal intervals."""
    mid = (np.arange(intervals) + 0.5) / intervals * solution.duration
    index = np.minimum(np.searchsorted(solution.times, mid, side="right") - 1, len(solution.acceleration) - 1)
    return solution.acceleration[index]
