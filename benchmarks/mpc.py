"""MPC solve time per sample for TECS (reels + end thrusters, 36 states, 9 inputs) beside the obvious
alternatives, all solving the same states:

* the default: stacked block-sparse problem, scaled variables, Clarabel without iterative refinement;
* the same with Clarabel's iterative refinement (its default), with OSQP, and unscaled (both solvers);
* the per-stage cvxpy writing (matrix variables, one quad_form per stage slice), which makes cvxpy
  add an auxiliary copy of every slice;
* rebuilding the cvxpy problem every sample instead of re-solving the DPP one (horizon sweep).

Times are medians over the samples of a linear ZOH closed loop driven by the default controller, so
warm starts see a moving state as in a simulation; the loop runs three times and the best and worst
medians are shown (the machine is shared). Every variant is compared with the default's input at
every sample.

Run: python benchmarks/mpc.py   (goal: under 20 ms per sample for a 20-step horizon)
"""

from __future__ import annotations

import dataclasses
import time

import control
import cvxpy as cp
import numpy as np

import tethercontrol as tc
from tethercontrol.cases.circular import END_THRUSTERS, TECS_LIMITS, TENSIONS
from tethercontrol.controllers.predictive import MPCController

INPUTS = TENSIONS + END_THRUSTERS
LIMITS = dataclasses.replace(TECS_LIMITS, tension_window=(353.0, 407.0))
SAMPLES = 40
REPEATS = 3


class SlicedMPC(MPCController):
    """The same QP written per stage, as cvxpy invites: matrix variables z (n x N+1), w (m x N)."""

    def _build(self) -> None:
        stage = self._scaled_stage()
        n, m, horizon = self.sub.A.shape[0], self.sub.B.shape[1], self.horizon
        self.dx0 = cp.Parameter(n)
        z, w = cp.Variable((n, horizon + 1)), cp.Variable((m, horizon))
        slack = cp.Variable((stage.soft_rows.shape[0], horizon), nonneg=True)
        constraints = [
            z[:, 0] == cp.multiply(1.0 / stage.s_x, self.dx0),
            z[:, 1:] == stage.a_z @ z[:, :-1] + stage.b_z @ w,
            stage.soft_rows @ z[:, 1:] - slack <= stage.soft_bounds[:, None],
        ]
        for k in range(m):
            if np.isfinite(stage.w_low[k]):
                constraints.append(w[k, :] >= stage.w_low[k])
            if np.isfinite(stage.w_high[k]):
                constraints.append(w[k, :] <= stage.w_high[k])
        q_z, r_w = np.diag(stage.q_z), np.diag(stage.r_w)
        cost = sum(cp.quad_form(z[:, k], q_z) for k in range(1, horizon))
        cost += sum(cp.quad_form(w[:, k], r_w) for k in range(horizon))
        cost += cp.quad_form(z[:, horizon], cp.psd_wrap(stage.p_z)) + self.slack_weight * cp.sum(slack)
        self.problem = cp.Problem(cp.Minimize(cost), constraints)
        self._w, self._slack, self._s_u = cp.vec(w, order="F"), cp.vec(slack, order="F"), stage.s_u


def drive(lin, x: np.ndarray, variants: dict[str, MPCController]) -> dict[str, float]:
    """Run the linear ZOH closed loop driven by the first variant for SAMPLES samples; every variant
    solves each state. Returns each variant's largest input deviation from the first [N]."""
    first = next(iter(variants.values()))
    sub = first.sub  # the model on the controlled inputs; the controllers return absolute inputs
    discrete = control.c2d(control.ss(sub.A, sub.B, np.eye(sub.A.shape[0]), 0), first.sample_time, method="zoh")
    ad, bd = np.asarray(discrete.A), np.asarray(discrete.B)
    deviation = dict.fromkeys(variants, 0.0)
    for k in range(SAMPLES):
        inputs = {label: mpc.compute(k * first.sample_time, x) for label, mpc in variants.items()}
        reference = next(iter(inputs.values()))
        for label, u in inputs.items():
            deviation[label] = max(deviation[label], float(np.abs(u - reference).max()))
        x = lin.state + ad @ (x - lin.state) + bd @ (reference - sub.inputs)
    return deviation


def repeat_medians(mpc: MPCController) -> np.ndarray:
    """Median solve time [s] of each repeat of ``drive`` (the very first solve, which also compiles
    the problem, left out). The shared machine only ever adds time, so the best repeat is the cost."""
    times = np.asarray(mpc.solve_times, dtype=float).reshape(-1, SAMPLES)
    return np.array([np.median(chunk[1:] if k == 0 else chunk) for k, chunk in enumerate(times)])


def main() -> None:
    system = dataclasses.replace(tc.presets.tecs_reeled(), structural_damping_ratio=0.012)
    lin = tc.linearize(tc.Model(system))
    x = lin.state.copy()
    x[0] += 0.05

    def mpc(cls=MPCController, horizon: int = 20, **options) -> MPCController:
        return cls(lin, INPUTS, sample_time=30.0, horizon=horizon, limits=LIMITS, **options)

    variants = {
        "stacked, scaled, Clarabel (default)": mpc(),
        "  with iterative refinement": mpc(solver_options={}),
        "  OSQP": mpc(solver="OSQP"),
        "  unscaled": mpc(scaled=False),
        "  OSQP, unscaled": mpc(solver="OSQP", scaled=False),
        "per-stage slices, Clarabel": mpc(SlicedMPC),
    }
    runs = [drive(lin, x, variants) for _ in range(REPEATS)]
    deviation = {label: max(run[label] for run in runs) for label in variants}
    medians = {label: repeat_medians(controller) for label, controller in variants.items()}
    base = medians["stacked, scaled, Clarabel (default)"].min()
    print(f"median solve time over {SAMPLES} samples, best and worst of {REPEATS} repeats of the loop")
    print(f"{'horizon 20':<36} {'best [ms]':>9} {'worst [ms]':>10} {'ratio':>6} {'max |du - du_default| [N]':>26}")
    for label, median in medians.items():
        best, worst = 1e3 * median.min(), 1e3 * median.max()
        print(f"{label:<36} {best:>9.1f} {worst:>10.1f} {median.min() / base:>6.2f} {deviation[label]:>26.3g}")
    print(f"{'horizon':>7} {'build [s]':>10} {'re-solve median [ms]':>21} {'rebuild+solve [ms]':>19} {'ratio':>6}")
    for horizon in (5, 10, 20, 40):
        start = time.perf_counter()
        controller = mpc(horizon=horizon)
        build = time.perf_counter() - start
        for _ in range(REPEATS):
            drive(lin, x, {"default": controller})
        resolve = repeat_medians(controller).min()
        rebuild = []
        for _ in range(3):
            start = time.perf_counter()
            mpc(horizon=horizon).compute(0.0, x)
            rebuild.append(time.perf_counter() - start)
        rebuilt = float(np.median(rebuild))
        print(f"{horizon:>7} {build:>10.3f} {1e3 * resolve:>21.1f} {1e3 * rebuilt:>19.1f} {rebuilt / resolve:>6.1f}")


if __name__ == "__main__":
    main()
