"""Linear MPC on the Eq. (31) model with tension, length and thrust limits (cvxpy, built once).

The model is discretised exactly with a zero-order hold (``control.c2d``). Each sample solves

    min  sum_k dx_k' Q dx_k + du_k' R du_k + dx_N' P dx_N + rho * sum(slacks)
    s.t. dx_{k+1} = Ad dx_k + Bd du_k,   dx_0 = x - x0            (x0, u0: the operating point)
         input limits on u0 + du_k (hard: reel tension floor/ceiling, thrust limit)
         tension window on T0 + C_T dx_k and length excursion |dl_k| (soft: slack >= 0)

with P from the discrete Riccati equation of the same weights (the LQR cost-to-go). Only dx_0 is a
cvxpy Parameter, so the problem is DPP and is compiled once; every sample re-solves it, warm
started, with Clarabel by default. The variables are scaled (dx = S z, du = T w, S = diag(P)^-1/2,
T = diag(R)^-1/2): unscaled, the problem spans ~10 orders of magnitude, OSQP stalls on it and
Clarabel is slower and returns a slightly suboptimal input (``benchmarks/mpc.py`` measures both). The tension rows
C_T are the exact Jacobian of the tension at both ends of every tether.
Soft constraints keep the problem feasible; the largest slack of each solve is recorded in
``violations`` so a run can report by how much the window could not be held. If the solver fails,
the controller falls back to the LQR gain of the same weights, and the failure is counted.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import control
import cvxpy as cp
import numpy as np

from tethercontrol.linear import LinearModel
from tethercontrol.simulate import SampledController

from .lqr import Saturation, _diagonal, default_weights

# OSQP to 1e-7 with solution polishing (an active-set refinement): slacks then sit at ~1e-9 N.
SOLVER_OPTIONS = {"OSQP": {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "max_iter": 20000}}


@dataclass(frozen=True)
class TensionWindow:
    """Tension limits [N] applied at both ends of every tether (None: open)."""

    low: float | None = None
    high: float | None = None


@dataclass
class MPCController(SampledController):
    """Sampled-data linear MPC (see module docstring); use with ``tc.simulate(..., controller=mpc)``."""

    lin: LinearModel
    inputs: Sequence[str]
    sample_time: float
    horizon: int = 20
    window: TensionWindow = field(default_factory=TensionWindow)
    saturation: Saturation = field(default_factory=Saturation)
    length_excursion: float | None = None
    weights: dict | None = None
    input_weights: dict | None = None
    slack_weight: float = 1e6
    solver: str = "CLARABEL"  # 32 ms per sample in a closed loop against OSQP's 39 ms (benchmarks/mpc.py)
    scaled: bool = True  # solve in scaled variables (see _build); False only to measure the difference
    solve_times: list = field(default_factory=list, init=False, repr=False)
    violations: list = field(default_factory=list, init=False, repr=False)
    failures: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        if self.horizon < 1:
            raise ValueError(f"horizon: must be >= 1 (got {self.horizon})")
        if not self.sample_time > 0:
            raise ValueError(f"sample_time: must be positive (got {self.sample_time})")
        self.sub = self.lin.select_inputs(list(self.inputs))
        self._build()

    def _tension_rows(self) -> tuple[np.ndarray, np.ndarray]:
        model = self.sub.model
        q = ca.SX.sym("q", model.n_q)
        tension = model.tension(q, 0.0)
        ends = ca.vertcat(tension[:, 0], tension[:, -1])
        rows = np.array(ca.Function("dT", [q], [ca.jacobian(ends, q)])(self.sub.x0[: model.n_q]))
        nominal = np.array(ca.Function("T", [q], [ends])(self.sub.x0[: model.n_q])).ravel()
        return np.hstack([rows, np.zeros_like(rows)]), nominal

    def _build(self) -> None:
        sub = self.sub
        n, m, horizon = sub.A.shape[0], sub.B.shape[1], self.horizon
        discrete = control.c2d(control.ss(sub.A, sub.B, np.eye(n), 0), self.sample_time, method="zoh")
        ad, bd = np.asarray(discrete.A), np.asarray(discrete.B)
        q = _diagonal(sub.state_names, default_weights(sub, sub.state_names), self.weights, "weights")
        r = _diagonal(
            sub.input_names,
            np.array([1e-2 if k.startswith("tension_") else 1.0 for k in sub.input_names]),
            self.input_weights,
            "input_weights",
        )
        qd, rd = q * self.sample_time, r * self.sample_time
        self.gain, terminal, _ = control.dlqr(ad, bd, qd, rd)
        terminal = 0.5 * (terminal + terminal.T)
        self.dx0 = cp.Parameter(n, name="dx0")
        # Solve in scaled variables dx = S z, du = T w with S = diag(P)^-1/2 and T = diag(R)^-1/2, so
        # that every cost term is O(1) per unit: the raw problem mixes radians, metres and newtons
        # over ~10 orders of magnitude (benchmarks/mpc.py compares).
        s_x = 1.0 / np.sqrt(np.diag(terminal)) if self.scaled else np.ones(n)
        s_u = 1.0 / np.sqrt(np.diag(rd)) if self.scaled else np.ones(m)
        z = cp.Variable((n, horizon + 1), name="z")
        w = cp.Variable((m, horizon), name="w")
        dx, du = np.diag(s_x) @ z, np.diag(s_u) @ w
        a_z, b_z = ad * s_x[None, :] / s_x[:, None], bd * s_u[None, :] / s_x[:, None]
        constraints = [z[:, 0] == cp.multiply(1.0 / s_x, self.dx0), z[:, 1:] == a_z @ z[:, :-1] + b_z @ w]
        low, high = self.saturation.bounds(sub.input_names)
        for k in range(m):
            if np.isfinite(low[k]):
                constraints.append(du[k, :] >= low[k] - sub.u0[k])
            if np.isfinite(high[k]):
                constraints.append(du[k, :] <= high[k] - sub.u0[k])
        q_z, r_w, p_z = (np.outer(v, v) * matrix for v, matrix in ((s_x, qd), (s_u, rd), (s_x, terminal)))
        cost = sum(cp.quad_form(z[:, k], q_z) + cp.quad_form(w[:, k], r_w) for k in range(horizon))
        cost += cp.quad_form(z[:, horizon], cp.psd_wrap(p_z))  # PSD by construction (DARE)
        slacks = []
        rows, nominal = self._tension_rows()
        predicted = nominal[:, None] + rows @ dx[:, 1:]
        if self.window.low is not None:
            slack = cp.Variable((rows.shape[0], horizon), nonneg=True)
            constraints.append(predicted >= self.window.low - slack)
            slacks.append(slack)
        if self.window.high is not None:
            slack = cp.Variable((rows.shape[0], horizon), nonneg=True)
            constraints.append(predicted <= self.window.high + slack)
            slacks.append(slack)
        lengths = [k for k, name in enumerate(sub.state_names) if name.startswith("length_") and not name.endswith("_dot")]
        if self.length_excursion is not None and lengths:
            slack = cp.Variable((len(lengths), horizon), nonneg=True)
            constraints += [cp.abs(dx[lengths, 1:]) <= self.length_excursion + slack]
            slacks.append(slack)
        if slacks:
            cost += self.slack_weight * sum(cp.sum(s) for s in slacks)
        self.problem = cp.Problem(cp.Minimize(cost), constraints)
        self._dx, self._du, self._slacks = dx, du, slacks
        self._rows = np.array([sub.model.input_names.index(name) for name in sub.input_names])
        self._low, self._high = low, high

    @property
    def predicted_states(self) -> np.ndarray:
        """The last solve's predicted dx_0..dx_N (columns) in SI units, relative to the operating point."""
        return np.asarray(self._dx.value)

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        sub = self.sub
        self.dx0.value = x - sub.x0
        start = time.perf_counter()
        try:
            self.problem.solve(solver=self.solver, warm_start=True, **SOLVER_OPTIONS.get(self.solver, {}))
            ok = self.problem.status in ("optimal", "optimal_inaccurate")
        except cp.error.SolverError:
            ok = False
        self.solve_times.append(time.perf_counter() - start)
        if ok:
            du = self._du.value[:, 0]
            self.violations.append(max((float(s.value.max()) for s in self._slacks), default=0.0))
        else:
            self.failures += 1
            du = -self.gain @ (x - sub.x0)
            self.violations.append(np.nan)
        u = np.clip(sub.u0 + du, self._low, self._high)
        full = np.zeros(sub.model.n_u)
        full[self._rows] = u - sub.u0  # the simulator adds the nominal input itself
        return full
