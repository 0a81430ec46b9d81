"""What watching for slack between outputs costs the bead model's CVODES route: one TECS orbit,
damped (BDF) and undamped (Adams), integrated with the slack quadratures (``integration.integrate``,
today's route) and without them (the same right-hand side compiled with no quadrature, through the
same CVODES calls), side by side in one run.

Run: python benchmarks/truth_slack_watch.py [--beads 8] [--repeats 2]

Case: presets.tecs() from theta_1 = 0.02 rad, one orbit, 4001 outputs; damped at the paper's 1.2 %.
Reported per case: the best wall time of each route (warm: compiled once before), their ratio, and
the integrator's steps (the same in both: the quadratures are outside CVODES's error test).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import casadi as ca
import numpy as np

import tethercontrol as tc
from tethercontrol.model.compiled import compiled
from tethercontrol.truth.integration import _cvodes, _options, chain_right_hand_side, integrate, symbolic_call
from tethercontrol.truth.simulate import prepared_run


def unwatched(rhs, method: str) -> ca.Function:
    """The right-hand side without its slack margins, compiled as ``for_cvodes`` compiles it."""

    def build() -> ca.Function:
        function = rhs.build()
        inputs, (derivative, algebraic, quad, _) = symbolic_call(function)
        return ca.Function(
            function.name(), inputs, [derivative, algebraic, quad, ca.SX(0, 1)], function.name_in(), function.name_out()
        )

    derivatives = ("forward", "jacobian") if method == "bdf" else ("forward",)
    return compiled(rhs.name, (rhs.key, "unwatched"), build, derivatives)


def best(repeats: int, run, *args, **kwargs) -> tuple[float, object]:
    """(the best wall time of ``repeats`` calls of ``run(*args, **kwargs)`` [s], the last result)."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run(*args, **kwargs)
        times.append(time.perf_counter() - start)
    return min(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beads", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    tecs = tc.presets.tecs(initial=None)
    orbit = 2.0 * math.pi / tecs.orbit.mean_motion
    outputs = np.linspace(0.0, orbit, 4001)
    for label, system, method in (
        ("damped, BDF", dataclasses.replace(tecs, structural_damping_ratio=0.012), "bdf"),
        ("undamped, Adams", tecs, "adams"),
    ):
        start = prepared_run(system, orbit, args.beads, {"theta_1": 0.02}, None, outputs)
        chain, x, damping = start.chain, start.x, start.damping
        p = chain.parameters(damping)
        options = _options(method, 1e-12, 1e-9, 10**8)
        plain = unwatched(chain_right_hand_side(chain), method)
        integrate(chain, x, outputs[:3], p, method=method)  # compiled before the timing, as the other route
        watched_time, watched = best(args.repeats, integrate, chain, x, outputs, p, method=method)
        plain_time, bare = best(args.repeats, _cvodes, plain, x, outputs, p, options, 400)
        print(
            f"{label:16s} K = {args.beads}: watched {watched_time:6.2f} s, unwatched {plain_time:6.2f} s, "
            f"ratio {watched_time / plain_time:.2f}; steps {watched.stats['steps']} / {bare.stats['steps']}"
        )


if __name__ == "__main__":
    main()
