"""MPC solve time per sample for TECS (reels + end thrusters, 42 states, 9 inputs) vs horizon, beside
the obvious alternatives: rebuilding the cvxpy problem every sample instead of re-solving the DPP one,
and the solver/scaling choices (scaled OSQP, the default, against scaled and unscaled Clarabel).

Run: python benchmarks/mpc.py   (goal: under 20 ms per sample for a 20-step horizon)
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import tethercontrol as tc
from controllers.mpc import MPCController, TensionWindow
from controllers.scenarios import END_THRUSTERS, TECS_SATURATION, TENSIONS


def solver_choices(lin, window, x) -> None:
    print(f"{'horizon 20':<28} {'re-solve median [ms]':>21} {'max |du - du_default|':>22}")
    reference = None
    for label, options in (
        ("scaled, OSQP (default)", {}),
        ("scaled, Clarabel", {"solver": "CLARABEL"}),
        ("unscaled, Clarabel", {"solver": "CLARABEL", "scaled": False}),
    ):
        mpc = MPCController(
            lin, TENSIONS + END_THRUSTERS, sample_time=30.0, horizon=20, window=window, saturation=TECS_SATURATION, **options
        )
        du = [mpc.compute(0.0, x) for _ in range(6)][-1]
        reference = du if reference is None else reference
        print(f"{label:<28} {1e3 * float(np.median(mpc.solve_times[1:])):>21.1f} {np.abs(du - reference).max():>22.3g}")


def main() -> None:
    system = dataclasses.replace(tc.presets.tecs_reeled(), structural_damping_ratio=0.012)
    lin = tc.linearize(tc.Model(system))
    window = TensionWindow(353.0, 407.0)
    x = lin.x0.copy()
    x[0] += 0.05
    solver_choices(lin, window, x)
    print(f"{'horizon':>7} {'build [s]':>10} {'re-solve median [ms]':>21} {'rebuild+solve [ms]':>19} {'ratio':>6}")
    for horizon in (5, 10, 20, 40):
        start = time.perf_counter()
        mpc = MPCController(
            lin, TENSIONS + END_THRUSTERS, sample_time=30.0, horizon=horizon, window=window, saturation=TECS_SATURATION
        )
        build = time.perf_counter() - start
        for _ in range(6):
            mpc.compute(0.0, x)
        resolve = float(np.median(mpc.solve_times[1:]))
        rebuild = []
        for _ in range(3):
            start = time.perf_counter()
            fresh = MPCController(
                lin, TENSIONS + END_THRUSTERS, sample_time=30.0, horizon=horizon, window=window, saturation=TECS_SATURATION
            )
            fresh.compute(0.0, x)
            rebuild.append(time.perf_counter() - start)
        rebuilt = float(np.median(rebuild))
        print(f"{horizon:>7} {build:>10.3f} {1e3 * resolve:>21.1f} {1e3 * rebuilt:>19.1f} {rebuilt / resolve:>6.1f}")


if __name__ == "__main__":
    main()
