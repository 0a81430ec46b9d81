"""Model build time and one right-hand-side evaluation for N = 2, 4, 11, 21, 41 bodies.

Run: python benchmarks/model_build.py
Systems: N = 4 is TECS; the others are the Table 2 first-case tether (100 km, 1e5 kg + 500 kg)
split into N-1 segments, one mode per direction each (the paper's segmented-tether model).
Reports degrees of freedom, CasADi instruction counts of M and f, build time (expressions + Functions)
and the median wall time of one state-derivative evaluation (M, f and the linear solve), interpreted.
"""

from __future__ import annotations

import time

import numpy as np

import tethercontrol as tc


def system_with(bodies: int) -> tc.TetheredSystem:
    if bodies == 4:
        return tc.presets.tecs(initial=None)
    return tc.presets.table2_two_body(1, segments=bodies - 1)


def median_time(fn, repeats: int = 30) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return float(np.median(samples))


def main() -> None:
    print(f"{'N':>4} {'DOF':>5} {'build [s]':>10} {'M instr':>9} {'f instr':>9} {'xdot eval [ms]':>15} {'M+f eval [ms]':>14}")
    for bodies in (2, 4, 11, 21, 41):
        system = system_with(bodies)
        start = time.perf_counter()
        model = tc.Model(system)
        build = time.perf_counter() - start
        eq = tc.equilibrium(model)
        x = np.concatenate([eq.vector + 1e-3, np.full(model.n_q, 1e-4)])
        u = model.zero_input()
        xdot = median_time(lambda model=model, x=x, u=u: model.state_derivative(x, u, 0.0, 0.0))
        q, qd = x[: model.n_q], x[model.n_q :]
        parts = median_time(lambda model=model, q=q, qd=qd, u=u: (model.mass_matrix(q, 0.0), model.forces(q, qd, u, 0.0, 0.0)))
        print(
            f"{bodies:>4} {model.n_q:>5} {build:>10.3f} {model.mass_matrix.n_instructions():>9} "
            f"{model.forces.n_instructions():>9} {1e3 * xdot:>15.3f} {1e3 * parts:>14.3f}"
        )


if __name__ == "__main__":
    main()
