"""Optimal deployment-rate profiles: a CasADi/IPOPT optimal-control problem on the model's own
expressions, replayed in the full flexible model as a tabulated profile.

Built like every family (``tethercontrol.controllers``)::

    solution = tc.controllers.optimal_deployment(system, ["tension_2"], final_length=10e3, duration=5600.0,
                                                 weights={...}, limits=Limits(...))

``inputs``: the reel of the deployed tether, ``tension_j`` (in the OCP model every tether is on a
reel). ``weights`` (:data:`OBJECTIVE_WEIGHTS`): the objective terms below. ``limits``:
``tension_window`` low side = the tension floor (default: none), ``reel_rate`` and
``reel_acceleration`` (defaults for the same change dl in T: Eq. (32)'s peak rate 2 |dl| / T and
twice its peak acceleration, 4 pi |dl| / T^2);
input bounds, a tension ceiling and a length excursion are refused. The result, a
:class:`DeploymentSolution`, replays as a prescribed length (``solution.profile()``), or through a reel
with ``tc.controllers.rupp(..., profile=solution.profile())``.

Problem: tether j's unstretched length is driven kinematically, l'' = a(t)
with a piecewise constant on ``intervals`` control intervals; every other coordinate follows Eq. (26)
with every tether length a coordinate, held by l'' = 0 except tether j's. The rows of M q'' = f
without the length rows give the other accelerations, and the length rows give each reel force
u = f_l - M_l q''. Two models (:func:`ocp_system`):

* reduced (default): rigid tethers (mode counts 0), no damping. The floor applies to the reel
  forces, the tension where each tether leaves its deployer; a rigid tether has no strain, so its
  far end is not part of this model (the nonlinear replay checks both ends, ``deployment_replays``);
* ``flexible``: the system's own modes and structural damping, the same equations that
  ``tc.simulate`` replays (agreement to the integrator tolerance, tested). The floor applies to the
  strain tension at both ends of every tether. Warm-start it from the reduced optimum
  (``warm_start=optimal_deployment(system, ...)``).

Transcription: single shooting, each control interval integrated by CVODES in normalised time (so the
final time can be a variable); IPOPT with a full-memory L-BFGS; derivatives in reverse mode (CVODES
adjoints). Chosen by measurement on TECS (``benchmarks/ocp.py`` and docs/validation.md):

* 200 s of the reduced model: 12 ms to integrate, 75 ms for an adjoint gradient, 1.4 s for forward
  sensitivities in all 19 directions; so every integrated quantity in a constraint costs adjoints,
  and the tension floor enters as one smooth minimum per tether end (Kreisselmeier-Steinhauser),
  conservative: ks >= 0 implies every sample is at or above the floor;
* direct collocation (Radau, 112 subintervals, exact Hessian): 2.1 s per constraint Jacobian and 6.5 s
  per Hessian in CasADi's MX AD, and 0.5 GB of generated C code;
* IDAS on the implicit DAE, compiled: 5x faster, but its adjoint gradients were 0.1-1 % off and
  stalled L-BFGS; CVODES with a numeric QR solve on the reduced TECS model: its backward problem
  fails (CV_TOO_MUCH_WORK). The flexible model uses that QR form, compiled (its symbolic solve would
  be too large); on the flexible dumbbell its adjoint gradient matches central differences to 1e-7.
  Its generated C grows fast with the coordinates: 60 MB for the flexible TECS model, which gcc
  did not compile in 5 minutes, so the flexible OCP serves small systems.

Length and rate are polynomial in the controls, so their limits need no integration. Constraints:
start at rest at the stationkeeping equilibrium of the initial length; end at ``final_length`` with
l' = 0; |l'| <= reel rate at the knots (where a piecewise-linear rate peaks); |a| <= reel
acceleration; tensions >= the floor at ``samples`` points per interval and on both sides of every
knot (a flexible tether's longitudinal oscillation between samples is not bounded: the replay checks
it).
Objective, weighted and scale-free (each term is O(1) for a deployment that leaves 0.01 rad of
libration, so the weights compare directly): ``terminal_libration``, the libration energy left at
the end, sum_j (theta_j^2 + phi_j^2 + (theta_j'^2 + phi_j'^2)/Omega^2) / (0.01 rad)^2;
``integrated_libration``, the time average of sum_j (theta_j^2 + phi_j^2) / (0.01 rad)^2;
``effort``, the mean of (a T^2/dl)^2; ``final_time``, T/``duration``. With ``free_final_time`` T is a
variable in ``time_bounds`` (default [``duration``/2, ``duration``]).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol.analysis.equilibrium import equilibrium
from tethercontrol.analysis.linear import damping_coefficient
from tethercontrol.controllers.limits import Limits, merged_weights
from tethercontrol.errors import InputError, SolverError
from tethercontrol.model.compiled import compiled
from tethercontrol.model.plant import Model
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.profiles import TabulatedProfile
from tethercontrol.system.variants import ocp_system, reference_system

LIBRATION_SCALE = 0.01  # rad: the objective's unit of libration amplitude
KS_SHARPNESS = 400.0  # smooth-minimum sharpness per tension scale: margin <= 1.2 % of it at 113 samples
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
REDUCED_TOLERANCE = 1e-10  # CVODES rtol = atol of the reduced model
FLEXIBLE_TOLERANCE = 1e-10  # the flexible dumbbell's adjoint gradient then matches central differences to 1e-7


class DeploymentError(SolverError):
    """IPOPT did not solve the problem; ``last`` holds, as a DeploymentSolution, its feasible iterate
    of least objective (the last iterate if none is feasible)."""

    def __init__(self, message: str, last: DeploymentSolution):
        super().__init__(message)
        self.last = last


OBJECTIVE_WEIGHTS = {"terminal_libration": 1.0, "integrated_libration": 0.0, "effort": 1e-4, "final_time": 0.0}


@dataclass
class DeploymentSolution:
    """The optimal profile and the OCP model's prediction (:func:`optimal_deployment`).

    Attributes
    ----------
    times : numpy.ndarray
        The control knots [s].
    length, rate : numpy.ndarray
        Unstretched length [m] and rate [m/s] of the deployed tether at the knots.
    acceleration : numpy.ndarray
        l'' on each interval [m/s^2].
    states : numpy.ndarray
        The OCP model's predicted trajectory, rows: knots, columns ``state_names`` [SI].
    state_names : tuple of str
        Names of the OCP model's states.
    sample_times : numpy.ndarray
        Times of the tension samples [s].
    tensions : numpy.ndarray
        Predicted tensions [N], rows: samples, columns ``tension_names``.
    tension_names : tuple of str
        ``tension_j_<deployer end>`` (the reel force of every tether), or with ``flexible``
        ``tension_j_lower`` and ``tension_j_upper`` of every tether.
    status : str
        IPOPT's return status (``Solve_Succeeded``, ``Solved_To_Acceptable_Level``, ...).
    iterations : int
        IPOPT iterations.
    solve_time : float
        Wall time of the build and solve [s].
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
        """The deployment time T [s] (shorter than asked with ``free_final_time``)."""
        return float(self.times[-1] - self.times[0])

    def profile(self) -> TabulatedProfile:
        """The optimal l(t) as a tabulated profile: lengths and rates at the knots, replayed as the
        C1 cubic Hermite interpolant, which is the exact piecewise quadratic."""
        return TabulatedProfile(tuple(self.times), tuple(self.length), "optimal_deployment", rates=tuple(self.rate))

    def predicted(self, name: str) -> np.ndarray:
        """One predicted state at the knots, by name (e.g. ``theta_2``, ``length_2_dot``)."""
        return self.states[:, self.state_names.index(name)]

    def knot_tensions(self) -> np.ndarray:
        """Predicted tensions at the knots (rows; columns ``tension_names``) [N]."""
        per = (len(self.sample_times) - 1) // (len(self.times) - 1)
        return self.tensions[::per]

    def columns(self) -> dict[str, np.ndarray]:
        """At the knots: ``t`` [s], ``length`` [m], ``rate`` [m/s], ``acceleration`` [m/s^2] (of the
        interval that starts there; 0 at the end), ``predicted_<name>`` for every libration angle and
        its rate [rad, rad/s], and ``predicted_<tension name>`` [N]."""
        data = {"t": self.times, "length": self.length, "rate": self.rate, "acceleration": np.append(self.acceleration, 0.0)}
        for name in self.state_names:
            if name.split("_")[0] in ("theta", "phi"):
                data[f"predicted_{name}"] = self.predicted(name)
        for name, column in zip(self.tension_names, self.knot_tensions().T, strict=True):
            data[f"predicted_{name}"] = column
        return data

    def to_dataframe(self):
        """:meth:`columns` as a pandas DataFrame, one row per knot."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def to_dict(self) -> dict:
        """JSON-ready: the solve (``status``, ``iterations``, ``solve_time`` [s], ``duration`` [s]),
        ``columns`` at the knots (:meth:`columns`), and the predicted trajectory (``state_names``,
        ``states`` per knot) and tensions (``tension_names``, ``sample_times`` [s], ``tensions`` [N])."""
        return {
            "status": self.status,
            "iterations": self.iterations,
            "solve_time": self.solve_time,
            "duration": self.duration,
            "columns": {name: values.tolist() for name, values in self.columns().items()},
            "state_names": list(self.state_names),
            "states": self.states.tolist(),
            "tension_names": list(self.tension_names),
            "sample_times": self.sample_times.tolist(),
            "tensions": self.tensions.tolist(),
        }

    def plot(self, title: str = ""):
        """A matplotlib Figure: length [km] and rate [m/s] of the deployed tether, predicted tensions
        [N] and predicted in-plane librations [deg] against time [s]."""
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
        axes[0].plot(self.times, self.length / 1e3, lw=0.9)
        axes[0].set_ylabel("length [km]")
        axes[1].plot(self.times, self.rate, lw=0.9)
        axes[1].set_ylabel("rate [m/s]")
        for name, column in zip(self.tension_names, self.tensions.T, strict=True):
            axes[2].plot(self.sample_times, column, lw=0.9, label=name)
        axes[2].set_ylabel("tension [N]")
        for name in self.state_names:
            if name.startswith("theta_") and not name.endswith("_dot"):
                axes[3].plot(self.times, np.degrees(self.predicted(name)), lw=0.9, label=name)
        axes[3].set_ylabel("theta [deg]")
        for ax in axes:
            ax.grid(alpha=0.3)
        for ax in axes[2:]:
            ax.legend(fontsize=7, loc="upper right", ncol=3)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(title or f"optimal deployment: {self.status}")
        fig.tight_layout()
        return fig


def replay_damping(system: TetheredSystem, moved: Sequence[int]) -> float:
    """The damping coefficient c [s] of Eq. (21) that ``tc.simulate`` uses when it replays a profile
    of the tethers ``moved`` in ``system`` (its stationkeeping model, those tethers at fixed length)."""
    if system.structural_damping_ratio == 0.0:
        return 0.0
    tethers = list(system.tethers)
    for tether in moved:
        tethers[tether - 1] = dataclasses.replace(tethers[tether - 1], length_control="fixed", profile=None)
    reference = Model(reference_system(dataclasses.replace(system, tethers=tuple(tethers))))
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
        self.angles = [i for i, name in enumerate(model.names) if name.split("_")[0] in ("theta", "phi")]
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


def optimal_deployment(
    system: TetheredSystem,
    inputs: Sequence[str],
    *,
    final_length: float,
    duration: float,
    weights: Mapping[str, float] | None = None,
    limits: Limits | None = None,
    intervals: int = 28,
    samples: int = 4,
    free_final_time: bool = False,
    time_bounds: tuple[float, float] | None = None,
    warm_start: DeploymentSolution | None = None,
    flexible: bool = False,
    max_iterations: int = 300,
    progress: bool = True,
) -> DeploymentSolution:
    """Solve the deployment OCP (module docstring): one tether from the stationkeeping equilibrium
    at its current length to ``final_length``.

    Parameters
    ----------
    system
        The system; the deployed tether starts at its ``length``.
    inputs
        The reel of the deployed tether, ``["tension_j"]`` (tether j, 1-based).
    final_length
        Unstretched length at the end [m].
    duration
        Deployment time T [s] (with ``free_final_time``, its upper bound by default).
    weights
        Objective weights over :data:`OBJECTIVE_WEIGHTS`: ``terminal_libration``,
        ``integrated_libration``, ``effort``, ``final_time``.
    limits
        ``tension_window`` = (floor, None) [N]: the floor applies to every tension the model reports
        (reel forces, or with ``flexible`` both ends of every tether) at ``samples`` points per interval
        and on both sides of every knot; ``reel_rate`` [m/s] and ``reel_acceleration`` [m/s^2]
        (defaults in the module docstring). Input bounds, a ceiling and a length excursion are refused.
    intervals
        Control intervals (piecewise-constant l'').
    samples
        Tension samples per interval.
    free_final_time
        Let T vary in ``time_bounds``.
    time_bounds
        (lower, upper) of T [s]; default: (``duration``/2, ``duration``).
    warm_start
        A previous solution (e.g. the reduced optimum, or a neighbouring problem's) that supplies the
        initial acceleration profile and final time; default: Eq. (32).
    flexible
        Optimise on the flexible model (the system's modes and damping), best warm-started from the
        reduced optimum; default: the rigid reduced model.
    max_iterations
        IPOPT's iteration cap.
    progress
        Print IPOPT's iteration log.

    Returns
    -------
    DeploymentSolution
        The profile at the knots and the OCP model's prediction; ``solution.profile()`` replays it.

    Raises
    ------
    DeploymentError
        IPOPT did not solve the problem; ``error.last`` holds the last iterate.
    ValueError
        A bad input name, weight, limit or problem size (the message names it).
    """
    tether = _deployed_tether(system, inputs)
    if not final_length > 0:
        raise ValueError(f"final_length: must be positive (got {final_length})")
    if final_length == system.tethers[tether - 1].length:
        raise ValueError("final_length: equals the tether's initial length; nothing to deploy")
    check_problem(duration, intervals, samples, time_bounds, max_iterations)
    origin = system.tethers[tether - 1].length
    settings = OcpSettings.of("optimal_deployment", weights, limits, final_length - origin, duration)
    began = time.perf_counter()
    ocp = OcpModel(system, {tether: 1.0}, flexible)
    fields, _ = solve_ocp(
        ocp, origin, final_length, duration, settings, intervals=intervals, samples=samples,
        free_final_time=free_final_time, time_bounds=time_bounds, warm_start=warm_start, max_iterations=max_iterations,
        progress=progress,
    )  # fmt: skip
    return solved(DeploymentSolution(**fields, solve_time=time.perf_counter() - began))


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
    *,
    intervals: int,
    samples: int,
    free_final_time: bool,
    time_bounds: tuple[float, float] | None,
    warm_start: DeploymentSolution | None,
    max_iterations: int,
    progress: bool,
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
    lower_time, upper_time = (time_bounds or (0.5 * duration, duration)) if free_final_time else (duration, duration)
    n, omega = ocp.n, ocp.system.orbit.mean_motion
    start = np.concatenate([ocp.equilibrium.vector, np.zeros(n)])
    flow = ocp.flow(samples, FLEXIBLE_TOLERANCE if ocp.flexible else REDUCED_TOLERANCE)
    n_tensions = len(ocp.tension_names)

    opti = ca.Opti()
    accel = opti.variable(1, intervals)
    total = opti.variable() if free_final_time else ca.MX(duration)
    h = total / intervals
    length, rate = ca.MX(origin), ca.MX(0.0)
    lengths, rates = [length], [rate]
    for k in range(intervals):  # l and l' are polynomial in the controls: no integration needed
        lengths.append(lengths[-1] + rates[-1] * h + 0.5 * accel[k] * h**2)
        rates.append(rates[-1] + accel[k] * h)
    state, x_samples, output_samples = ca.MX(start), [ca.MX(start)], []
    offsets = ca.DM(np.arange(1, samples + 1) / samples).T
    for k in range(intervals):  # single shooting through CVODES (exact adjoint sensitivities)
        output_samples.append(ocp.outputs(state, accel[k], k * h))  # right limit at the knot
        out = flow(x0=state, p=ca.vertcat(accel[k], h, k * h))["xf"]
        x_samples.append(out)
        output_samples.append(ocp.outputs.map(samples)(out, accel[k], (k + offsets) * h))
        state = out[:, -1]
    # Reported samples: t = 0, then the end of every 1/samples of an interval (left limits at knots);
    # the floor also holds the right limits at the knots, where a jump in l'' changes the tension.
    states = ca.horzcat(*x_samples)
    reported = [0] + [k * (samples + 1) + i for k in range(intervals) for i in range(1, samples + 1)]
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
    if free_final_time:
        opti.subject_to(opti.bounded(lower_time, total, upper_time))
    end = states[:, -1]
    velocities = [n + i for i in ocp.angles]
    terminal = (ca.sumsqr(end[ocp.angles]) + ca.sumsqr(end[velocities]) / omega**2) / LIBRATION_SCALE**2
    mean_libration = ca.sumsqr(states[ocp.angles, 1:]) / (intervals * samples) / LIBRATION_SCALE**2
    effort = ca.sumsqr(accel) / intervals * (total**2 / abs(delta)) ** 2
    opti.minimize(
        objective["terminal_libration"] * terminal
        + objective["integrated_libration"] * mean_libration
        + objective["effort"] * effort
        + objective["final_time"] * total / duration
    )
    guess_time = upper_time if warm_start is None else float(np.clip(warm_start.duration, lower_time, upper_time))
    guess = _eq32_accelerations(delta, guess_time, intervals) if warm_start is None else _resample(warm_start, intervals)
    opti.set_initial(accel, guess)
    if free_final_time:
        opti.set_initial(total, guess_time)
    ipopt = {  # "sb": no IPOPT banner (its iteration log, with progress, is what a user reads)
        "print_level": 5 if progress else 0, "sb": "yes", "max_iter": max_iterations, "tol": 1e-6, "acceptable_tol": 1e-4,
        "acceptable_iter": 5, "hessian_approximation": "limited-memory",
        # A memory as long as the decision vector makes L-BFGS full BFGS here (measured on TECS:
        # 18 iterations and 21 objective evaluations against 39 and 132 with IPOPT's default of 6).
        "limited_memory_max_history": max(6, intervals + int(free_final_time)),
    } | dict(acceptable or {})  # fmt: skip
    # Reverse mode for every derivative: CVODES adjoints (measured 10x cheaper than the forward
    # sensitivities CasADi would otherwise pick for the constraint Jacobian).
    opti.solver("ipopt", {"print_time": False, "oracle_options": {"ad_weight": 1.0, "ad_weight_sp": 1.0}}, ipopt)
    # Every iterate: IPOPT's filter can step from a better point to a worse one.
    variables, iterates = [accel] + ([total] if free_final_time else []), []
    opti.callback(lambda _: iterates.append([ca.DM(opti.debug.value(v)).reshape(v.shape) for v in variables]))
    try:
        value = opti.solve().value
    except RuntimeError:
        value = _best_iterate(opti, variables, iterates)
    final_time = float(value(total))
    x = np.array(value(states)).reshape(2 * n, -1)
    predicted = np.array(value(outputs)).reshape(n_tensions + len(ocp.drive_names), -1).T
    fields = {
        "times": np.linspace(0.0, final_time, intervals + 1),
        "length": np.array(value(ca.vertcat(*lengths))).ravel(),  # the exact piecewise quadratic
        "rate": np.array(value(ca.vertcat(*rates))).ravel(),
        "acceleration": np.array(value(accel)).ravel(),
        "states": x[:, ::samples].T,
        "state_names": ocp.model.state_names,
        "sample_times": np.linspace(0.0, final_time, intervals * samples + 1),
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


def solved(solution: DeploymentSolution) -> DeploymentSolution:
    """``solution``, or DeploymentError (with it as ``last``) if IPOPT did not solve the problem."""
    if solution.status not in SUCCESS:
        raise DeploymentError(f"IPOPT did not converge: {solution.status} after {solution.iterations} iterations", solution)
    return solution


def _deployed_tether(system: TetheredSystem, inputs: Sequence[str]) -> int:
    """The tether j of the one reel ``inputs`` names (``tension_j``)."""
    reels = [f"tension_{j}" for j in range(1, system.n_tethers + 1)]
    names = list(inputs)
    if len(names) != 1 or names[0] not in reels:
        raise InputError("inputs", f"optimal_deployment drives one reel, one of {reels} (got {names})")
    return reels.index(names[0]) + 1


# Building the problem costs about 0.9 s per control interval on a 2-core machine (the TECS transfer:
# 70 s at 28 intervals, 146 s at 112, one IPOPT iteration), so 100,000 intervals would build for a day.
MAX_INTERVALS = 500


def check_problem(
    duration: float, intervals: int, samples: int, time_bounds: tuple[float, float] | None, max_iterations: int
) -> None:
    """InputError naming the first bad problem size of a kinematic OCP."""
    if not duration > 0:
        raise InputError("duration", f"must be positive (got {duration})")
    if not 2 <= intervals <= MAX_INTERVALS:
        raise InputError(
            "intervals",
            f"must be in 2..{MAX_INTERVALS} (got {intervals}): each interval is a shooting segment, built "
            "and integrated at every IPOPT iteration",
        )
    if samples < 1:
        raise InputError("samples", f"must be >= 1 (got {samples})")
    if time_bounds is not None and not 0 < time_bounds[0] <= time_bounds[1]:
        raise InputError("time_bounds", f"need 0 < lower <= upper (got {time_bounds})")
    if max_iterations < 0:
        raise InputError("max_iterations", f"must be >= 0 (got {max_iterations})")


def _eq32_accelerations(delta: float, duration: float, intervals: int) -> np.ndarray:
    """Eq. (32)'s l'' = (dl/T)(2 pi/T) sin(2 pi t/T) at the interval midpoints."""
    mid = (np.arange(intervals) + 0.5) * duration / intervals
    return delta / duration * 2.0 * math.pi / duration * np.sin(2.0 * math.pi * mid / duration)


def _resample(solution: DeploymentSolution, intervals: int) -> np.ndarray:
    """A solution's piecewise-constant acceleration at the midpoints of ``intervals`` equal intervals."""
    mid = (np.arange(intervals) + 0.5) / intervals * solution.duration
    index = np.minimum(np.searchsorted(solution.times, mid, side="right") - 1, len(solution.acceleration) - 1)
    return solution.acceleration[index]
