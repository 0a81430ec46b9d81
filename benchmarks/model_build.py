"""Model build time and size for N = 2 ... 201 bodies, and the obvious alternative beside it.

Run: python benchmarks/model_build.py [--max-bodies 201]
Systems: N = 4 is TECS; the others are the Table 2 first-case tether (100 km, 1e5 kg + 500 kg)
split into N-1 segments, one mode per direction each (the paper's segmented-tether model).

Per N, in this process with the per-structure cache cleared: the build of the residual Function
(templates mapped over the tethers, MX) and of the structured Jacobians, the MX graph size (which does
not grow with N), one residual evaluation and one evaluation of the Jacobians dR/dq, dR/dqdot, dR/du, M.
Beside it, for N <= 21: CasADi's own AD of the same residual, ``jacobian(R, q)`` etc. (the obvious
route), its build and one evaluation, and the ratio.
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

import tethercontrol as tc
from tethercontrol.model.plant import model_functions

BODIES = (2, 4, 11, 21, 41, 81, 201)


def system_with(bodies: int) -> tc.TetheredSystem:
    if bodies == 4:
        return tc.presets.tecs(initial=None)
    return tc.presets.table2_two_body(1, segments=bodies - 1)


def timed(fn):
    start = time.perf_counter()
    value = fn()
    return time.perf_counter() - start, value


def best_of(fn, repeats: int = 5) -> float:
    return min(timed(fn)[0] for _ in range(repeats))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-bodies", type=int, default=201)
    args = parser.parse_args()
    header = f"{'N':>4} {'DOF':>5} {'R build':>8} {'J build':>8} {'MX nodes R/J':>13} {'R eval':>9} {'J eval':>9}"
    print(header + f" {'AD build':>9} {'AD eval':>9} {'eval ratio':>10}")
    for bodies in (b for b in BODIES if b <= args.max_bodies):
        print(row(bodies), flush=True)


def row(bodies: int) -> str:
    model_functions.cache_clear()
    model = tc.Model(system_with(bodies))
    functions = model.functions
    r_build, residual = timed(lambda: functions.residual)
    j_build, jacobians = timed(lambda: functions.residual_jacobians)
    eq = tc.equilibrium(model)
    zero = np.zeros(model.n_q)
    point = (eq.state[: model.n_q] + 1e-3, zero + 1e-5, zero, np.zeros(model.n_u), 0.0, 0.0, model.p)
    r_eval = best_of(lambda: residual(*point))
    j_eval = best_of(lambda: jacobians(*point), 3)
    line = (
        f"{bodies:>4} {model.n_q:>5} {r_build:>8.3f} {j_build:>8.3f} "
        f"{residual.n_instructions():>6}/{jacobians.n_instructions():<6} {1e3 * r_eval:>7.2f}ms {1e3 * j_eval:>7.1f}ms"
    )
    if bodies <= 21:
        sym = functions.assembly.symbols
        inputs = [sym[k] for k in ("q", "v", "a", "u", "t", "c", "p")]
        residual_mx = functions.assembly.residual
        ad_build, by_ad = timed(
            lambda: ca.Function("ad", inputs, [ca.jacobian(residual_mx, sym[k]) for k in ("q", "v", "u", "a")])
        )
        ad_eval = best_of(lambda: by_ad(*point), 3)
        line += f" {ad_build:>8.2f}s {1e3 * ad_eval:>7.1f}ms {ad_eval / j_eval:>9.1f}x"
    return line


if __name__ == "__main__":
    main()
