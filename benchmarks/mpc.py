"""MPC solve time per sample for TECS (reels + end thrusters, 42 states, 9 inputs) vs horizon, beside
the obvious alternatives: rebuilding the cvxpy problem every sample instead of re-solving the DPP one,
and the solver/scaling choices (scaled Clarabel, the default, against scaled OSQP and unscaled
Clarabel). Solve times are medians over 30 samples of the linear closed loop, so warm starts see a
moving state as in a simulation (re-solving one state is not representative for OSQP: 9 ms there).

Run: python benchmarks/mpc.py   (goal: under 20 ms per sample for a 20-step horizon)
"""

from __future__ import annotations

import dataclasses
import time

import control
import numpy as np

import tethercontrol as tc
from controllers.mpc import MPCController, TensionWindow
from controllers.scenarios import END_THRUSTERS, TECS_SATURATION, TENSIONS


def closed_loop_solves(mpc: MPCController, lin, x: np.ndarray, samples: int = 30) -> tuple[float, np.ndarray]:
    """Median solve time [s] over ``samples`` samples of the linear ZOH closed loop from x (each solve
    warm-started from the previous sample's, as in a simulation), and the first input."""
    discrete = control.c2d(control.ss(lin.A, lin.B, np.eye(lin.A.shape[0]), 0), mpc.sample_time, method="zoh")
    ad, bd = np.asarray(discrete.A), np.asarray(discrete.B)
    first = mpc.compute(0.0, x)
    u = first
    for k in range(1, samples):
        x = lin.x0 + ad @ (x - lin.x0) + bd @ u
        u = mpc.compute(k * mpc.sample_time, x)
    return float(np.median(mpc.solve_times[1:])), first


def solver_choices(lin, window, x) -> None:
    print(f"{'horizon 20':<28} {'closed-loop median [ms]':>24} {'max |du - du_default| [N]':>26}")
    reference = None
    for label, options in (
        ("scaled, Clarabel (default)", {}),
        ("scaled, OSQP", {"solver": "OSQP"}),
        ("unscaled, Clarabel", {"scaled": False}),
    ):
        mpc = MPCController(
            lin, TENSIONS + END_THRUSTERS, sample_time=30.0, horizon=20, window=window, saturation=TECS_SATURATION, **options
        )
        median, du = closed_loop_solves(mpc, lin, x)
        reference = du if reference is None else reference
        print(f"{label:<28} {1e3 * median:>24.1f} {np.abs(du - reference).max():>26.3g}")


def main() -> None:
    system = dataclasses.replace(tc.presets.tecs_reeled(), structural_damping_ratio=0.012)
    lin = tc.linearize(tc.Model(system))
    window = TensionWindow(353.0, 407.0)
    x = lin.x0.copy()
    x[0] += 0.05
    solver_choices(lin, window, x)
    print(f"{'horizon':>7} {'build [s]':>10} {'closed-loop median [ms]':>24} {'rebuild+solve [ms]':>19} {'ratio':>6}")
    for horizon in (5, 10, 20, 40):
        start = time.perf_counter()
        mpc = MPCController(
            lin, TENSIONS + END_THRUSTERS, sample_time=30.0, horizon=horizon, window=window, saturation=TECS_SATURATION
        )
        build = time.perf_counter() - start
        resolve, _ = closed_loop_solves(mpc, lin, x)
        rebuild = []
        for _ in range(3):
            start = time.perf_counter()
            fresh = MPCController(
                lin, TENSIONS + END_THRUSTERS, sample_time=30.0, horizon=horizon, window=window, saturation=TECS_SATURATION
            )
            fresh.compute(0.0, x)
            rebuild.append(time.perf_counter() - start)
        rebuilt = float(np.median(rebuild))
        print(f"{horizon:>7} {build:>10.3f} {1e3 * resolve:>24.1f} {1e3 * rebuilt:>19.1f} {rebuilt / resolve:>6.1f}")


if __name__ == "__main__":
    main()
