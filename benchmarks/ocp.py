"""Optimal deployment OCP on TECS (tether 2, 1 km -> 10 km in 5,600 s; controllers/deployment.py):
build + solve time and IPOPT iterations, with and without the tension floor; beside them, the
derivative costs that chose the transcription (200 s of the reduced model: integration, adjoint
gradient, forward sensitivities in all directions). With --flexible: the flexible OCP warm-started
from the reduced optimum against the same started from Eq. (32), on a flexible dumbbell (2 km,
5 g/m, 2 -> 6 km in 3,000 s; the flexible TECS model's compiled right-hand side is too large).

Run: python benchmarks/ocp.py [--flexible] [--floor 300 [--max-iterations 40]]   (goal: under 60 s)
The first flexible run compiles the dumbbell's right-hand side (~16 s, cached afterwards).
The floor cases run only with --floor (2-6 minutes each): an inactive floor converges, a binding one
progresses slowly under L-BFGS (docs/validation.md), so they stop at --max-iterations and say so.
"""

from __future__ import annotations

import argparse
import time

import casadi as ca

import tethercontrol as tc
from tethercontrol.cases.circular import tecs_one_km
from tethercontrol.controllers import Limits
from tethercontrol.controllers.deployment import optimal_deployment
from tethercontrol.planning.ocp_model import REDUCED_TOLERANCE, OcpModel
from tethercontrol.planning.solution import PlanningError


def derivative_costs() -> None:
    ocp = OcpModel(tecs_one_km(), {2: 1.0})
    flow = ocp.flow(4, REDUCED_TOLERANCE)
    start = ocp.equilibrium.state.copy()
    x0, a = ca.MX.sym("x0", 2 * ocp.n), ca.MX.sym("a")
    end = flow(x0=x0, p=ca.vertcat(a, 200.0, 0.0))["xf"][:, -1]
    variables = ca.vertcat(x0, a)
    runs = {
        "integrate": ca.Function("plain", [x0, a], [end]),
        "adjoint gradient": ca.Function("adjoint", [x0, a], [ca.gradient(ca.sumsqr(end), variables)]),
        f"forward sensitivities ({variables.shape[0]} directions)": ca.Function("fwd", [x0, a], [ca.jacobian(end, variables)]),
    }
    print(f"200 s of the reduced TECS model (CVODES, tolerance {REDUCED_TOLERANCE:g}):")
    base = None
    for label, function in runs.items():
        began = time.perf_counter()
        function(start, 1e-3)
        elapsed = time.perf_counter() - began
        base = base or elapsed
        print(f"  {label:<40} {1e3 * elapsed:9.1f} ms  ({elapsed / base:5.1f}x integrate)")


def flexible_dumbbell() -> tc.TetheredSystem:
    tether = tc.Tether(2.0e3, 5e-3, 2.8e5, tc.Modes(1, 1, 1), "fixed", None, "lower")
    bodies = (tc.Body(1.0e5, "station"), tc.Body(500.0, "subsatellite"))
    return tc.TetheredSystem(bodies, (tether,), tc.Orbit(radius=6657.0e3), "flexible dumbbell")


def solve(label: str, problem=(tecs_one_km, 2, 10.0e3, 5600.0), **options):
    began = time.perf_counter()
    system, tether, final_length, duration = problem
    try:
        reel = [f"tension_{tether}"]
        solution = optimal_deployment(system(), reel, final_length=final_length, duration=duration, progress=False, **options)
    except PlanningError as exc:
        solution = exc.last
    elapsed = time.perf_counter() - began
    angles = [name for name in solution.state_names if name.startswith("theta_") and not name.endswith("_dot")]
    terminal = max(abs(solution.predicted(name)[-1]) for name in angles)
    print(
        f"  {label:<44} {elapsed:7.1f} s  {solution.iterations:4d} iterations  "
        f"min predicted tension {solution.tensions.min():7.1f} N  terminal |theta| {terminal:.1e} rad  {solution.status}"
    )
    return solution


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flexible", action="store_true", help="also solve on the flexible model, warm and cold started")
    parser.add_argument("--floor", type=float, help="also solve with this tension floor [N], cold and warm started")
    parser.add_argument("--max-iterations", type=int, default=40, help="IPOPT iteration cap for the floor cases")
    args = parser.parse_args()
    derivative_costs()
    print("TECS deployment OCP (build + solve):")
    free = solve("no floor, from Eq. (32)")
    if args.flexible:
        dumbbell = (flexible_dumbbell, 1, 6.0e3, 3000.0)
        print("flexible dumbbell deployment OCP, 8 intervals (build + solve):")
        reduced = solve("reduced model, from Eq. (32)", dumbbell, intervals=8)
        solve("flexible, warm start from the reduced optimum", dumbbell, intervals=8, flexible=True, warm_start=reduced)
        solve("flexible, from Eq. (32)", dumbbell, intervals=8, flexible=True)
    if args.floor is not None:
        capped = {"limits": Limits(tension_window=(args.floor, None)), "max_iterations": args.max_iterations}
        solve(f"floor {args.floor:g} N, from Eq. (32)", **capped)
        solve(f"floor {args.floor:g} N, warm start from the no-floor optimum", warm_start=free, **capped)


if __name__ == "__main__":
    main()
