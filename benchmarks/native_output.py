"""Cost of keeping native solver output off the console (tethercontrol/solver_output.py).

Every integrator call of ``tc.simulate`` runs inside ``native_output.captured()`` (redirect of file
descriptors 1 and 2 into a temporary file, and of sys.stdout/sys.stderr). Measured side by side:
the same IDAS call (one 20 s step of a rigid dumbbell's pitch, the shortest call a sampled
controller makes) bare and captured; the capture around an empty block; and, for scale, building
the integrator and calling it, which ``tc.simulate`` does for every call.

Run: python benchmarks/native_output.py
"""

from __future__ import annotations

import contextlib
import time

import casadi as ca
import numpy as np

from tethercontrol.solver_output import captured

REPEATS = 2000


def per_call(block, context) -> float:
    """Median wall time [s] of ``block()`` inside ``context()`` over REPEATS calls, in ten batches."""
    batches = []
    for _ in range(10):
        start = time.perf_counter()
        for _ in range(REPEATS // 10):
            with context():
                block()
        batches.append((time.perf_counter() - start) / (REPEATS // 10))
    return float(np.median(batches))


def main() -> None:
    theta, rate = ca.SX.sym("theta"), ca.SX.sym("rate")
    omega = 1.1e-3  # rad/s: the planar pitch of a rigid dumbbell, theta'' = -3 Omega^2 sin theta cos theta
    ode = ca.vertcat(rate, -3 * omega**2 * ca.sin(theta) * ca.cos(theta))
    integrator = ca.integrator("step", "idas", {"x": ca.vertcat(theta, rate), "ode": ode}, 0.0, [20.0])
    x0 = np.array([0.05, 0.0])

    def step():
        integrator(x0=x0)

    def build_and_step():
        ca.integrator("step", "idas", {"x": ca.vertcat(theta, rate), "ode": ode}, 0.0, [20.0])(x0=x0)

    def nothing():
        pass

    bare = per_call(step, contextlib.nullcontext)
    wrapped = per_call(step, captured)
    empty = per_call(nothing, captured)
    built = per_call(build_and_step, contextlib.nullcontext)
    print(f"median over {REPEATS} calls")
    print(f"{'IDAS step, bare':<32} {1e6 * bare:9.1f} us")
    print(f"{'IDAS step, captured':<32} {1e6 * wrapped:9.1f} us   ratio {wrapped / bare:5.2f}")
    print(f"{'captured(), empty block':<32} {1e6 * empty:9.1f} us")
    print(f"{'IDAS built and stepped, bare':<32} {1e6 * built:9.1f} us   capture adds {empty / built:.1%}")


if __name__ == "__main__":
    main()
