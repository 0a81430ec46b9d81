"""Linear MPC on the Eq. (31) model with tension, length and thrust limits (cvxpy, built once).

Built like every family (``tethercontrol.controllers``)::

    controller = tc.controllers.mpc(lin, inputs, sample_time=30.0, horizon=20, weights={...}, limits=Limits(...))

``inputs`` and ``weights`` as for ``tc.controllers.lqr`` (the same default Q and R by state and input
name), plus ``weights["slack"]``: the penalty per unit of soft-constraint violation (default 1e6).
``limits``: ``bounds`` are hard input bounds (default: reel tensions >= 0), ``tension_window`` (at both ends of every
tether) and ``length_excursion`` soft state constraints; reel rate and acceleration limits are refused. The
controller is sampled: every ``sample_time`` s it plans ``horizon`` samples on the zero-order-hold model and returns
the absolute inputs u0 + du_0 of the plan. The largest slack of each solve is recorded in ``violations``. If the
solver fails, the controller falls back to the LQR gain of the same weights for that sample, counts the failure and
reports it: every fallback is an event of the run (``result.events``, with the solver's status) and the run warns
once. ``solver`` must be installed (``cvxpy.installed_solvers()``); it is checked when the controller is built.
The problem each sample solves: docs/tutorials/mpc.md, "The problem each sample solves"; how it is written and
solved, as measured: docs/decisions.md, "MPC: one compiled problem, stacked and scaled, solved by Clarabel".
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import control
import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from tethercontrol import checks
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.controllers.limits import Bound, Limits, checked_limits, open_as_none, weights_and_bounds
from tethercontrol.controllers.linear_quadratic import planned_weights, sample_time_within_orbit
from tethercontrol.errors import InputError
from tethercontrol.sim.contract import SampledController
from tethercontrol.system.actuator_declarations import Actuator

# Clarabel without iterative refinement of its KKT solves: in the scaled problem the refined and
# unrefined inputs agree to 1e-9 N while the solve takes 0.7x the time (benchmarks/mpc.py); its
# termination test still uses the true residuals. Its infeasibility tests at 1e-14 (default 1e-8):
# the QP is feasible and bounded by construction (every soft row has its slack, the input box is
# not empty, every cost term is >= 0), so a certificate of infeasibility can only be false; with
# the defaults, a window 1e6 N away (slacks of 1e6 at a penalty of 1e6) is declared "infeasible"
# at the first iteration, and solved in 15 at 1e-14. OSQP to 1e-7, polishing attempted (on TECS it
# does not succeed, and OSQP's inputs differ from Clarabel's by ~0.01 N).
SOLVER_OPTIONS = {
    "CLARABEL": {"iterative_refinement_enable": False, "tol_infeas_abs": 1e-14, "tol_infeas_rel": 1e-14},
    "OSQP": {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "max_iter": 20000},
}


@dataclass(frozen=True)
class ScaledStage:
    """One stage of the MPC QP in scaled variables z = S^-1 dx, w = T^-1 du: dynamics z' = a_z z + b_z w,
    diagonal running costs q_z, r_w, terminal cost p_z, input bounds w_low <= w <= w_high, soft rows
    soft_rows z <= soft_bounds; s_x = diag(S), s_u = diag(T)."""

    a_z: np.ndarray
    b_z: np.ndarray
    q_z: np.ndarray
    r_w: np.ndarray
    p_z: np.ndarray
    w_low: np.ndarray
    w_high: np.ndarray
    soft_rows: np.ndarray
    soft_bounds: np.ndarray
    s_x: np.ndarray
    s_u: np.ndarray


def installed_solver(name: object) -> str:
    """``name`` (any case) as cvxpy spells it, when that solver is installed; else an InputError
    naming ``solver`` and listing the installed ones."""
    installed = cp.installed_solvers()
    if not isinstance(name, str) or name.upper() not in installed:
        raise InputError("solver", f"not an installed cvxpy solver (got {name!r}); installed: {', '.join(installed)}")
    return name.upper()


SLACK_WEIGHT = 1e6  # default penalty per N (or m) of soft-constraint violation: far above any stage cost


def mpc(
    lin: LinearModel,
    inputs: Sequence[str],
    *,
    sample_time: float,
    horizon: int = 20,
    weights: Mapping[str, float] | None = None,
    limits: Limits | None = None,
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
    actuators: Sequence[Actuator] | None = None,
) -> MPCController:
    """Linear MPC on the Eq. (31) model for the named inputs (module docstring).

    Parameters
    ----------
    lin
        The linear model (``tc.linearize``); the operating point (x0, u0) is its equilibrium.
    inputs
        The model inputs the controller sets, by name.
    sample_time
        Sample time of the plan and of the zero-order hold [s].
    horizon
        Samples planned ahead.
    weights
        As for ``lqr`` (by state or input name), plus ``"slack"``: the penalty per unit of
        soft-constraint violation (default 1e6).
    limits
        ``bounds`` (hard) [N]; ``tension_window`` [N] and ``length_excursion`` [m] (soft); default:
        reel tensions >= 0. Reel rate and acceleration limits are refused.
    solver
        The cvxpy solver (default Clarabel).
    solver_options
        Its options; default: ``SOLVER_OPTIONS[solver]``.
    actuators
        Plan on the model with these actuators' states (as ``lqr(..., actuators=)``: the forces are
        states, weighed by ``force_<input>``, default 0, and read from the simulator's); the
        controller then runs only with these actuators.

    Returns
    -------
    MPCController
        A sampled controller for ``tc.simulate(..., controller=...)``; it records ``solve_times``
        [s], ``violations`` (the largest slack of each solve) and ``failures``.

    Raises
    ------
    InputError
        A limit the MPC cannot hold, a bad weight, horizon or sample time (finite, > 0 and shorter
        than the orbital period), inputs unknown or named twice, or a solver cvxpy does not have.
    """
    return MPCController(lin, inputs, sample_time, horizon, weights, limits, solver, solver_options, actuators=actuators)


@dataclass(frozen=True)
class MPCDesign:
    """What an MPC controller was built with (``controller.design``).

    Attributes
    ----------
    lin : LinearModel
        The model restricted to the controller's inputs.
    Q, R : numpy.ndarray
        The diagonal state and input weights of the stage cost (as ``lqr``'s).
    sample_time : float
        Sample time of the plan and the hold [s].
    horizon : int
        Samples planned ahead.
    slack_weight : float
        Penalty per unit of soft-constraint violation [per N or m].
    low, high : numpy.ndarray
        Hard input bounds [N] (-inf/inf where open).
    tension_window : (float or None, float or None)
        Soft bounds on the tension at both ends of every tether [N].
    length_excursion : float or None
        Soft bound on |l - l0| of every reel [m].
    solver : str
        The cvxpy solver.
    fallback_gain : numpy.ndarray
        The discrete LQR gain of the same weights, applied where a solve fails (inputs x states).
    state_names : tuple of str
        The states it plans on: ``lin``'s, then the actuators' where it plans on their states
        (``mpc(..., actuators=)``); empty: ``lin``'s.
    """

    lin: LinearModel
    Q: np.ndarray
    R: np.ndarray
    sample_time: float
    horizon: int
    slack_weight: float
    low: np.ndarray
    high: np.ndarray
    tension_window: Bound
    length_excursion: float | None
    solver: str
    fallback_gain: np.ndarray
    state_names: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """JSON-ready: ``system`` (name), ``state_names``, ``input_names``, ``sample_time`` [s],
        ``horizon``, ``solver``, ``slack_weight``, ``tension_window`` [N] and ``length_excursion``
        [m] (None where open), :func:`~tethercontrol.controllers.limits.weights_and_bounds`
        (``state_weights``, ``input_weights``, ``low``, ``high``) and ``fallback_gain`` (rows: inputs)."""
        lin, names = self.lin, self.state_names or self.lin.state_names
        return {
            "system": lin.model.system.name,
            "state_names": list(names),
            "input_names": list(lin.input_names),
            "sample_time": float(self.sample_time),
            "horizon": int(self.horizon),
            "solver": self.solver,
            "slack_weight": float(self.slack_weight),
            "tension_window": [open_as_none(side) for side in self.tension_window],
            "length_excursion": open_as_none(self.length_excursion),
            **weights_and_bounds(names, lin.input_names, self.Q, self.R, self.low, self.high),
            "fallback_gain": np.asarray(self.fallback_gain, float).tolist(),
        }

    def to_dataframe(self):
        """The fallback gain as a table: one row per input, one column per state [N per state unit]."""
        import pandas as pd

        names = self.state_names or self.lin.state_names
        return pd.DataFrame(self.fallback_gain, index=list(self.lin.input_names), columns=list(names))


@dataclass
class MPCController(SampledController):
    """Sampled-data linear MPC (module docstring), built by :func:`mpc`.

    Attributes
    ----------
    solve_times : list of float
        Wall time of every solve [s].
    violations : list of float
        The largest slack of the soft constraints in every solve [N or m]; NaN where the solver failed.
    failures : int
        Solves that failed (the LQR gain of the same weights was applied instead; each is an event
        of the run, :meth:`take_events`).
    """

    lin: LinearModel
    input_names: Sequence[str]
    sample_time: float
    horizon: int = 20
    weights: Mapping[str, float] | None = None
    limits: Limits | None = None
    solver: str = "CLARABEL"
    solver_options: dict | None = None  # passed to the solver; None: SOLVER_OPTIONS[solver]
    scaled: bool = True  # solve in scaled variables (see _scaled_stage); False only to measure the difference
    actuators: Sequence[Actuator] | None = None  # plan on these actuators' states (``lqr``'s ``actuators=``)
    solve_times: list = field(default_factory=list, init=False, repr=False)
    violations: list = field(default_factory=list, init=False, repr=False)
    failures: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        checks.instance(self.lin, "lin", LinearModel, "a LinearModel (tc.linearize)")
        self.horizon = checks.integer(self.horizon, "horizon", 1)
        self.sample_time = sample_time_within_orbit(self.sample_time, self.lin)
        self.limits = checked_limits(self.limits)
        self.limits.check("mpc", ("bounds", "tension_window", "length_excursion"))
        self.input_names = checks.names(self.input_names, "inputs", self.lin.input_names, what="input")
        self.solver = installed_solver(self.solver)
        if self.solver_options is not None and not isinstance(self.solver_options, Mapping):
            raise InputError("solver_options", f"must be a mapping of option names to values (got {self.solver_options!r})")
        self._events: list[tuple[float, str]] = []
        self.sub = self.lin.select_inputs(list(self.input_names))
        self._options = SOLVER_OPTIONS.get(self.solver, {}) if self.solver_options is None else dict(self.solver_options)
        self._low, self._high = self.limits.input_bounds(self.sub.input_names)
        self.plan, self._q, self._r, extra = planned_weights(self.sub, self.actuators, self.weights, {"slack": SLACK_WEIGHT})
        if self.actuators is not None:  # the simulator hands such a controller its actuators' states
            self.actuators = self.plan.actuators
        self.state_names = tuple(self.plan.state_names)
        self.slack_weight = extra["slack"]
        self._build()

    def __getstate__(self) -> dict:
        """The design's arguments and the record so far: the cvxpy problem (and the solver object
        behind it, which does not pickle) is rebuilt on load, as :func:`mpc` built it."""
        arguments = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return {**arguments, "events": list(self._events)}

    def __setstate__(self, state: dict) -> None:
        recorded = {name: state.pop(name) for name in ("solve_times", "violations", "failures", "events")}
        self.__dict__.update(state)
        self.__post_init__()
        self.solve_times, self.violations, self.failures = recorded["solve_times"], recorded["violations"], recorded["failures"]
        self._events = recorded["events"]

    @property
    def design(self) -> MPCDesign:
        """The weights, bounds, horizon and fallback gain the controller plans with."""
        limits = self.limits
        return MPCDesign(
            self.sub, self._q, self._r, self.sample_time, self.horizon, self.slack_weight, self._low, self._high,
            limits.tension_window, limits.length_excursion, self.solver, np.asarray(self.gain), self.state_names,
        )  # fmt: skip

    def _tension_rows(self) -> tuple[np.ndarray, np.ndarray]:
        model = self.sub.model
        q = ca.SX.sym("q", model.n_q)
        tension = model.tension(q, 0.0)
        ends = ca.vertcat(tension[:, 0], tension[:, -1])
        rows = np.array(ca.Function("dT", [q], [ca.jacobian(ends, q)])(self.sub.state[: model.n_q]))
        nominal = np.array(ca.Function("T", [q], [ends])(self.sub.state[: model.n_q])).ravel()
        rest = np.zeros((rows.shape[0], self.plan.A.shape[0] - model.n_q))  # the rates and any actuator states
        return np.hstack([rows, rest]), nominal

    def _scaled_stage(self) -> ScaledStage:
        """One stage of the QP in scaled variables; also sets ``gain`` (the LQR fallback)."""
        sub = self.plan
        n, m = sub.A.shape[0], sub.B.shape[1]
        discrete = control.c2d(control.ss(sub.A, sub.B, np.eye(n), 0), self.sample_time, method="zoh")
        ad, bd = np.asarray(discrete.A), np.asarray(discrete.B)
        qd, rd = self._q * self.sample_time, self._r * self.sample_time
        self.gain, terminal, _ = control.dlqr(ad, bd, qd, rd)
        terminal = 0.5 * (terminal + terminal.T)
        # Scaled variables dx = S z, du = T w with S = diag(P)^-1/2 and T = diag(R)^-1/2, so that every
        # cost term is O(1) per unit: the raw problem mixes radians, metres and newtons over ~10 orders
        # of magnitude (benchmarks/mpc.py compares).
        s_x = 1.0 / np.sqrt(np.diag(terminal)) if self.scaled else np.ones(n)
        s_u = 1.0 / np.sqrt(np.diag(rd)) if self.scaled else np.ones(m)
        soft_rows, soft_bounds = self._soft_rows(sub.state_names)
        return ScaledStage(
            a_z=ad * s_x[None, :] / s_x[:, None],
            b_z=bd * s_u[None, :] / s_x[:, None],
            q_z=np.diag(qd) * s_x**2,
            r_w=np.diag(rd) * s_u**2,
            p_z=np.outer(s_x, s_x) * terminal,
            w_low=(self._low - sub.inputs) / s_u,
            w_high=(self._high - sub.inputs) / s_u,
            soft_rows=soft_rows * s_x[None, :],
            soft_bounds=soft_bounds,
            s_x=s_x,
            s_u=s_u,
        )

    def _build(self) -> None:
        stage = self._scaled_stage()
        n, m, horizon = self.plan.A.shape[0], self.plan.B.shape[1], self.horizon
        # Stacked z = (z_1..z_N), w = (w_0..w_{N-1}) with block-sparse constant matrices: cvxpy passes
        # quad_form(Variable, constant) and sparse products straight to the solver, where slices of a
        # matrix variable cost an auxiliary copy each (benchmarks/mpc.py: 1.24x the solve time).
        self.dx0 = cp.Parameter(n, name="dx0")
        z = cp.Variable(n * horizon, name="z")
        w = cp.Variable(m * horizon, name="w")
        stages = sp.eye(horizon, format="csr")
        first = np.zeros((n * horizon, n))
        first[:n] = stage.a_z / stage.s_x[None, :]  # z_1 = a_z z_0 + b_z w_0 with z_0 = dx0 / s_x
        transition = sp.eye(n * horizon) - sp.kron(sp.eye(horizon, k=-1), stage.a_z)
        constraints = [transition @ z - sp.kron(stages, stage.b_z) @ w == first @ self.dx0]
        w_low, w_high = np.tile(stage.w_low, horizon), np.tile(stage.w_high, horizon)
        if np.isfinite(w_low).any():
            constraints.append(w[np.isfinite(w_low)] >= w_low[np.isfinite(w_low)])
        if np.isfinite(w_high).any():
            constraints.append(w[np.isfinite(w_high)] <= w_high[np.isfinite(w_high)])
        state_cost = sp.block_diag([sp.diags(np.tile(stage.q_z, horizon - 1)), stage.p_z], format="csc")
        cost = cp.quad_form(z, cp.psd_wrap(state_cost))  # PSD by construction (Q diagonal >= 0, P from the DARE)
        cost += cp.quad_form(w, sp.diags(np.tile(stage.r_w, horizon)))
        # Soft rows C dx_k <= d (k = 1..N), each with its own slack (an exact L1 penalty).
        self._slack = None
        if stage.soft_rows.shape[0]:
            self._slack = cp.Variable(stage.soft_rows.shape[0] * horizon, nonneg=True, name="slack")
            soft = sp.kron(stages, stage.soft_rows) @ z - self._slack <= np.tile(stage.soft_bounds, horizon)
            constraints.append(soft)
            cost += self.slack_weight * cp.sum(self._slack)
        self.problem = cp.Problem(cp.Minimize(cost), constraints)
        self._z, self._w, self._s_x, self._s_u = z, w, stage.s_x, stage.s_u

    def _soft_rows(self, state_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Rows C [per SI state unit] and bounds d of the soft constraints C dx <= d: tension window
        (T0 + C_T dx within [low, high]) and length excursion |dl| <= e."""
        rows, nominal = self._tension_rows()
        blocks, bounds = [], []
        low, high = self.limits.tension_window
        if low is not None:
            blocks.append(-rows)
            bounds.append(nominal - low)
        if high is not None:
            blocks.append(rows)
            bounds.append(high - nominal)
        lengths = [k for k, name in enumerate(state_names) if name.startswith("length_") and not name.endswith("_dot")]
        excursion = self.limits.length_excursion
        if excursion is not None and lengths:
            pick = np.eye(len(state_names))[lengths]
            blocks += [pick, -pick]
            bounds += [np.full(len(lengths), excursion)] * 2
        if not blocks:
            return np.zeros((0, len(state_names))), np.zeros(0)
        return np.vstack(blocks), np.concatenate(bounds)

    @property
    def predicted_states(self) -> np.ndarray:
        """The last solve's predicted dx_0..dx_N (columns) in SI units, relative to the operating point."""
        n, horizon = self.plan.A.shape[0], self.horizon
        later = self._s_x[:, None] * np.asarray(self._z.value).reshape(horizon, n).T
        return np.hstack([np.asarray(self.dx0.value)[:, None], later])

    @property
    def predicted_inputs(self) -> np.ndarray:
        """The last solve's planned du_0..du_{N-1} (columns) in SI units, relative to the operating point."""
        m = self.sub.B.shape[1]
        return self._s_u[:, None] * np.asarray(self._w.value).reshape(self.horizon, m).T

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        sub = self.plan
        self.dx0.value = x - sub.state
        start = time.perf_counter()
        try:
            # warm_start: OSQP starts from the last solution; Clarabel's solver object is updated, not rebuilt
            self.problem.solve(solver=self.solver, warm_start=True, **self._options)
            outcome = self.problem.status
        except cp.error.SolverError as exc:
            outcome = f"error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        self.solve_times.append(time.perf_counter() - start)
        if outcome in ("optimal", "optimal_inaccurate"):
            du = self.predicted_inputs[:, 0]
            self.violations.append(0.0 if self._slack is None else float(self._slack.value.max()))
        else:
            self.failures += 1
            du = -self.gain @ (x - sub.state)
            self.violations.append(np.nan)
            self._events.append((float(t), f"mpc: {self.solver} {outcome} at t = {t:.6g} s; the LQR gain was applied instead"))
        return np.clip(sub.inputs + du, self._low, self._high)

    def take_events(self) -> list[tuple[float, str]]:
        """The solves that failed since the last call, (t [s], what the solver said), each sample
        where the LQR gain of the same weights was applied instead."""
        events, self._events = self._events, []
        return events
