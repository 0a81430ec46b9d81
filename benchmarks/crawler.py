"""A driven crawler's climb: IDAS with and without the accelerations in its error test.

Run: python benchmarks/crawler.py
TECS's elevator, driven (coordinate crawler_3, input drive_3), tracks an Eq. (32) climb of 2 km in
2,000 s with a PD drive law; 2,500 s are simulated, with the output grid split into integrator calls
of 400 samples as tc.simulate does (every call restarts IDAS) and in one call. The accelerations are
algebraic (they follow from q and q'): with them in the error test, some restarts put IDAS into a
regime of failing Newton iterations (a Jacobian every step). tc.simulate leaves them out for systems
with a driven crawler; the table shows why.
"""

from __future__ import annotations

import importlib
import math
import time

import casadi as ca
import numpy as np

import tethercontrol as tc
from tethercontrol.system.profiles import PaperEq32
from tethercontrol.system.variants import crawling

simulation = importlib.import_module("tethercontrol.sim.simulator")


class Climb(tc.ContinuousController):
    input_names = ("drive_3",)

    def __init__(self, hold: float, law: PaperEq32):
        self.hold, self.target = hold, law

    def parameters(self) -> np.ndarray:
        return np.array([self.hold])

    def structure(self) -> tuple:
        return ("climb", repr(self.target))

    def law(self, model, x, t, p):
        n, k = model.n_q, model.coordinates.index("crawler_3")
        rate, mass = 2.0 * math.pi / 600.0, 5.0e3
        reference = self.target.expression(t, 0.0)
        return ca.vertcat(p[0] + mass * (rate**2 * (reference - x[k]) + 1.4 * rate * (ca.jacobian(reference, t) - x[n + k])))


def main() -> None:
    model = tc.Model(crawling(tc.presets.tecs(initial=None), 3, driven=True))
    hold = float(tc.equilibrium(model).inputs[model.input_names.index("drive_3")])
    controller = Climb(hold, PaperEq32(final_length=2.0e3, duration=2.0e3))
    times = np.linspace(0.0, 2500.0, 2501)
    tc.simulate(model, 10.0, controller=controller, progress=False)  # compile outside the timings
    original = simulation._Integrator.__init__
    print(f"{'error test':<28} {'calls':>6} {'steps':>8} {'Jacobians':>10} {'wall [s]':>9}")
    for label, suppress in (("q, q' and accelerations", False), ("q and q' (default here)", True)):

        def init(self, *args, suppress=suppress, **kwargs):
            original(self, *args, **kwargs)
            self.options["suppress_algebraic"] = suppress

        simulation._Integrator.__init__ = init
        try:
            for chunk in (400, len(times)):
                start = time.perf_counter()
                run = tc.simulate(model, 2500.0, controller=controller, t_eval=times, chunk=chunk, progress=False)
                stats = run.stats
                print(
                    f"{label:<28} {stats['integrator_calls']:>6} {stats['steps']:>8} {stats['jacobian_evaluations']:>10} "
                    f"{time.perf_counter() - start:>9.2f}"
                )
        finally:
            simulation._Integrator.__init__ = original


if __name__ == "__main__":
    main()
