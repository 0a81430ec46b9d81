"""Optimal deployment OCP on TECS (tether 2, 1 km -> 10 km in 5,600 s; controllers/deployment.py):
build + solve time and IPOPT iterations, with and without the tension floor, and the effect of a
warm start; beside them, the derivative costs that chose the transcription (one 200 s interval of
the reduced model: integration, adjoint gradient, forward sensitivities in all directions).

Run: python benchmarks/ocp.py [--floor 300 [--max-iterations 40]]   (goal: under 60 s for TECS)
The floor cases run only with --floor: each iteration then costs one adjoint more per tether (about
9 s against 3.5 s here), and on TECS L-BFGS makes erratic progress with the floor (a 300 N floor,
inactive, had not converged after 23 minutes; cause not yet diagnosed), so they stop at --max-iterations and say so.
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

from controllers.deployment import DeploymentError, _OcpModel, optimize_deployment
from controllers.scenarios import tecs_one_km


def derivative_costs() -> None:
    ocp = _OcpModel(tecs_one_km(), 2)
    flow = ocp.flow(4)
    start = np.concatenate([ocp.equilibrium.vector, np.zeros(ocp.n)])
    x0, a = ca.MX.sym("x0", 2 * ocp.n), ca.MX.sym("a")
    end = flow(x0=x0, p=ca.vertcat(a, 200.0, 0.0))["xf"][:, -1]
    variables = ca.vertcat(x0, a)
    runs = {
        "integrate": ca.Function("plain", [x0, a], [end]),
        "adjoint gradient": ca.Function("adjoint", [x0, a], [ca.gradient(ca.sumsqr(end), variables)]),
        f"forward sensitivities ({variables.shape[0]} directions)": ca.Function("fwd", [x0, a], [ca.jacobian(end, variables)]),
    }
    print("one 200 s interval of the reduced TECS model (CVODES, tolerance 1e-10):")
    base = None
    for label, function in runs.items():
        began = time.perf_counter()
        function(start, 1e-3)
        elapsed = time.perf_counter() - began
        base = base or elapsed
        print(f"  {label:<40} {1e3 * elapsed:9.1f} ms  ({elapsed / base:5.1f}x integrate)")


def solve(label: str, **options):
    began = time.perf_counter()
    try:
        solution = optimize_deployment(tecs_one_km(), 2, 10.0e3, 5600.0, progress=False, **options)
    except DeploymentError as exc:
        solution = exc.last
    elapsed = time.perf_counter() - began
    terminal = max(abs(solution.predicted(f"theta_{j}")[-1]) for j in (1, 2, 3))
    print(
        f"  {label:<44} {elapsed:7.1f} s  {solution.iterations:4d} iterations  "
        f"min reel tension {solution.tensions.min():7.1f} N  terminal |theta| {terminal:.1e} rad  {solution.status}"
    )
    return solution


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--floor", type=float, help="also solve with this tension floor [N], cold and warm started")
    parser.add_argument("--max-iterations", type=int, default=40, help="IPOPT iteration cap for the floor cases")
    args = parser.parse_args()
    derivative_costs()
    print("TECS deployment OCP (build + solve):")
    free = solve("no floor, from Eq. (32)")
    if args.floor is not None:
        capped = {"tension_floor": args.floor, "max_iterations": args.max_iterations}
        solve(f"floor {args.floor:g} N, from Eq. (32)", **capped)
        solve(f"floor {args.floor:g} N, warm start from the no-floor optimum", warm_start=free, **capped)


if __name__ == "__main__":
    main()
